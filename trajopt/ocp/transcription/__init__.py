"""Transcription of a `JumpProblem` into an NLP (CasADi Opti, solved by IPOPT): see `jump`."""

from trajopt.ocp.phases import Flight, Landing, Stance
from trajopt.ocp.transcription.jump import (
    CONTACT_MODE_RESOLUTION,
    NOMINAL_HOLD_SHARE,
    JumpTranscription,
    PhaseVariables,
    problem_robot,
    standing_q,
)

__all__ = [
    "CONTACT_MODE_RESOLUTION",
    "NOMINAL_HOLD_SHARE",
    "Flight",
    "JumpTranscription",
    "Landing",
    "PhaseVariables",
    "Stance",
    "problem_robot",
    "standing_q",
]
