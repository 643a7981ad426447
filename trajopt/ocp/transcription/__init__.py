"""Transcription of a `JumpProblem` into an NLP (CasADi Opti, solved by IPOPT).

`JumpTranscription` (`jump`) assembles the NLP phase by phase from builders, public functions
of an `NlpContext` (`context`: the problem, robot, CasADi functions and the Opti they write
into), one job each:

- `variables`: a phase's decision variables (`PhaseVariables`), for either scheme;
- `schemes`: the dynamics rows, RATTLE or implicit Euler (the schemes' physics);
- `limits`: posture limits and the torque(-speed) envelope at the knots;
- `contact`: the rigid paw (friction cone, anchors, static equilibria, the rigid stance);
- `compliant`: the simulator's compliant paw in the stance, and the lean's held paw;
- `flight`: the closed-form flight and the transcribed flight's momentum, ground, touchdown;
- `landing`: the plastic impact and the landing stance to rest;
- `cost`: the goal and the regularising terms;
- `guess`, `seeds`: the closed-form initial guess, and starts from other solutions.
"""

from trajopt.ocp.phases import Flight, Landing, Stance
from trajopt.ocp.transcription.compliant import CONTACT_MODE_RESOLUTION
from trajopt.ocp.transcription.context import NlpContext, new_context, problem_robot, standing_q
from trajopt.ocp.transcription.flight import NOMINAL_HOLD_SHARE
from trajopt.ocp.transcription.jump import JumpTranscription
from trajopt.ocp.transcription.variables import PhaseVariables

__all__ = [
    "CONTACT_MODE_RESOLUTION",
    "NOMINAL_HOLD_SHARE",
    "Flight",
    "JumpTranscription",
    "Landing",
    "NlpContext",
    "PhaseVariables",
    "Stance",
    "new_context",
    "problem_robot",
    "standing_q",
]
