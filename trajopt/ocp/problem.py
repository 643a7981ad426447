"""A jump problem: robot, gravity, phases, limits and objective (configuration only).

Degrees appear only here and at the CLI; everything is converted to SI by the properties.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from trajopt.model.olympus import OlympusParams, SpringModel
from trajopt.model.parametric import DesignVariables
from trajopt.ocp.phases import Flight, Landing, Phase, Stance
from trajopt.units import gravity_m_s2

OBJECTIVES = ("body-apex", "paw-clearance", "distance", "energy")
FLIGHT_POSTURES = ("nominal", "free")
LOSS_SOURCES = ("urdf", "calibrated")
SCHEMES = ("implicit-euler", "rattle")
PAW_CONTACTS = ("compliant", "rigid")


@dataclass(frozen=True)
class JumpLimits:
    """Hardware and posture limits enforced at every knot.

    `torque_limit_nm`: saturation of every 5-bar motor (the paper's experiments used 14.4-21.6,
    the AK70-10 peak is 24.8); with `torque_speed` the AK70-10 envelope (full torque to 225 rpm,
    zero at 382 rpm) also applies. `squat_deg`: largest thigh opening from vertical (paper: 120).
    `min_opening_deg`: smallest opening (thighs do not cross under the body). `knee_margin_deg`:
    the knee angle stays this far from 0 and 180 deg (calf not aligned with thigh: the 5-bar
    singularity where a motor loses leverage). `friction_coefficient`: paw-ground Coulomb cone
    of the rigid paw (a compliant paw takes its ContactModel's). `min_normal_force_fraction`:
    the stance normal force stays above this share of the weight per paw until the lift-off knot
    (a paw at zero force "on" the ground would be a hop, a flight the stance does not model).
    """

    torque_limit_nm: float = 24.8
    squat_deg: float = 120.0
    min_opening_deg: float = 0.0
    knee_margin_deg: float = 10.0
    friction_coefficient: float = 0.8
    torque_speed: bool = True
    max_landing_pitch_deg: float = 20.0  # planar jumps: body pitch at touchdown
    friction_use: float = 0.75  # share of the friction cone the stance may use (slip margin)
    min_normal_force_fraction: float = 0.5  # stance normal force >= this x weight per paw

    def __post_init__(self) -> None:
        checks = (
            ("torque_limit_nm", self.torque_limit_nm, 0.0, 24.8, "Nm (AK70-10 peak 24.8)"),
            ("squat_deg", self.squat_deg, 17.5, 150.0, "deg (nominal 17.5, paper max 120)"),
            ("min_opening_deg", self.min_opening_deg, -30.0, 17.5, "deg"),
            ("knee_margin_deg", self.knee_margin_deg, 0.0, 30.0, "deg"),
            ("friction_coefficient", self.friction_coefficient, 0.05, 3.0, ""),
            ("max_landing_pitch_deg", self.max_landing_pitch_deg, 0.0, 90.0, "deg"),
            ("friction_use", self.friction_use, 0.0, 1.0, "(share of the cone)"),
        )
        for name, value, lo, hi, unit in checks:
            if not (lo < value <= hi) or math.isnan(value):
                raise ValueError(f"{name} must be in ({lo}, {hi}] {unit}, got {value}")
        if not (0.0 <= self.min_normal_force_fraction < 1.0):
            raise ValueError(
                f"min_normal_force_fraction must be in [0, 1), got {self.min_normal_force_fraction}"
            )
        if self.min_opening_deg >= self.squat_deg:
            raise ValueError(
                f"min_opening_deg ({self.min_opening_deg}) must be below squat_deg ({self.squat_deg})"
            )

    @property
    def squat_rad(self) -> float:
        return math.radians(self.squat_deg)

    @property
    def min_opening_rad(self) -> float:
        return math.radians(self.min_opening_deg)

    @property
    def knee_margin_rad(self) -> float:
        return math.radians(self.knee_margin_deg)


@dataclass(frozen=True)
class JumpProblem:
    """What to optimise: a sequence of phases on a robot, under limits, for an objective.

    `robot`: the OLYMPUS variant (the rail one-leg rig for vertical jumps, the planar one-leg
    rig for forward jumps; :mod:`trajopt.ocp.library` builds the standard problems).
    `objective`: body-apex (maximise the body's apex height), paw-clearance (maximise the paw's
    apex height), distance (maximise the horizontal distance to touchdown), energy (least
    electrical energy reaching `target_height_m` or `target_distance_m`). `flight_posture`: the legs hold the nominal
    posture in flight (the paper, like-for-like) or take the best posture at the apex.
    `takeoff_angle_deg`: the COM's take-off direction from vertical (None: free; planar only).
    `spring_smoothing_m`: softplus width of the tension-only spring; `friction_smoothing_rad_s`:
    tanh width of Coulomb friction. `losses`: joint damping/friction from the URDF or the
    simulator's calibrated loss model. `design_variables`: co-design; these design numbers of
    `robot` (link lengths, spring stiffness) become decision variables within their box, the
    robot's numbers exact polynomials of them (:mod:`trajopt.model.parametric`), and `robot`'s
    values are the initial guess. `paw_contact`: "compliant" (default) models the paw in the
    stance as the simulator does (Hunt-Crossley normal force, stick spring-damper tangential
    force, lift-off when the penetration is gone), with the parameters of the simulator's
    `ContactModel` in `loss_model().contact`; "rigid" keeps the paw on the ground at its
    anchor (no-slip, zero penetration). `level_start`: a body free in pitch starts level
    (the robot standing, as the forward jumps do; otherwise the OCP may start from any
    balanced tilt, as the planar vertical jumps do: their optima start a few degrees tilted).
    """

    name: str
    robot: OlympusParams
    phases: tuple[Phase, ...] = (Stance(), Flight())
    gravity: str | float = "earth"
    limits: JumpLimits = field(default_factory=JumpLimits)
    objective: str = "body-apex"
    flight_posture: str = "nominal"
    takeoff_angle_deg: float | None = None
    target_height_m: float | None = None
    target_distance_m: float | None = None
    spring_smoothing_m: float = 0.002
    friction_smoothing_rad_s: float = 0.05
    losses: object = "urdf"  # "urdf" | "calibrated" | a trajopt.sim.losses.LossModel
    regularisation: float = 1e-4
    lock_pitch: bool = False  # planar only: the body pitch locked (a gantry, as the simulator's)
    landing_effort_weight: float = 0.0  # m of apex per s of (tau/limit)^2 after lift-off
    scheme: str = "rattle"  # stance transcription: rattle (2nd order) | implicit-euler
    design_variables: DesignVariables | None = None  # co-design (None: the design is fixed)
    paw_contact: str = "compliant"  # stance paw: compliant (the simulator's) | rigid
    level_start: bool = False  # free pitch: the jump starts standing with the body level

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.flight_posture not in FLIGHT_POSTURES:
            raise ValueError(
                f"flight_posture must be one of {FLIGHT_POSTURES}, got {self.flight_posture!r}"
            )
        if isinstance(self.losses, str) and self.losses not in LOSS_SOURCES:
            raise ValueError(
                f"losses must be one of {LOSS_SOURCES} or a trajopt.sim.losses.LossModel, "
                f"got {self.losses!r}"
            )
        gravity_m_s2(self.gravity)  # validates
        if not self.phases or not isinstance(self.phases[0], Stance):
            raise ValueError("phases must start with a Stance (the jump starts on the ground)")
        kinds = [type(p).__name__ for p in self.phases]
        allowed = (["Stance", "Flight"], ["Stance", "Flight", "Landing"])
        if kinds not in allowed:
            raise ValueError(f"phases must be Stance, Flight[, Landing]; got {kinds}")
        if isinstance(self.phases[-1], Landing) and self.phases[1].closed_form:
            raise ValueError("a Landing needs a transcribed Flight (Flight(knots=N) with N >= 4)")
        flight = self.phases[1]
        if isinstance(self.phases[-1], Landing) and (
            flight.release_knots or flight.max_velocity_step_rad_s is not None
        ):
            raise ValueError(
                "Flight.release_knots and max_velocity_step_rad_s shape a flight that ends the "
                "jump (RATTLE); a jump-and-land's flight is implicit Euler: leave them unset"
            )
        if self.objective == "distance" and self.robot.base != "planar":
            raise ValueError("objective 'distance' needs a planar robot (base='planar')")
        if self.takeoff_angle_deg is not None:
            if self.robot.base != "planar":
                raise ValueError("takeoff_angle_deg needs a planar robot (base='planar')")
            if not (-80.0 <= self.takeoff_angle_deg <= 80.0):
                raise ValueError(
                    f"takeoff_angle_deg must be in [-80, 80] deg from vertical, got "
                    f"{self.takeoff_angle_deg}"
                )
        if self.objective == "energy" and (self.target_height_m is None) == (
            self.target_distance_m is None
        ):
            raise ValueError(
                "objective 'energy' needs exactly one of target_height_m, target_distance_m"
            )
        if self.spring_smoothing_m <= 0.0 or self.spring_smoothing_m > 0.02:
            raise ValueError(
                f"spring_smoothing_m must be in (0, 0.02] m, got {self.spring_smoothing_m}"
            )
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.paw_contact not in PAW_CONTACTS:
            raise ValueError(f"paw_contact must be one of {PAW_CONTACTS}, got {self.paw_contact!r}")
        if self.paw_contact == "compliant" and self.scheme != "rattle":
            raise ValueError(
                "paw_contact='compliant' is transcribed with scheme='rattle' (the implicit-Euler "
                "stance is validated with the rigid paw): pass paw_contact='rigid'"
            )
        if self.phases and getattr(self.phases[0], "lean_knots", 0) and self.scheme != "rattle":
            raise ValueError(
                "Stance.lean_knots > 0 (two time grids) is transcribed with scheme='rattle' only; "
                "pass lean_knots=0 for the implicit-Euler stance"
            )
        if self.lock_pitch and self.robot.base != "planar":
            raise ValueError("lock_pitch needs a planar robot (base='planar')")
        if self.design_variables is not None:
            if self.lock_pitch:
                raise ValueError("design_variables cannot be combined with lock_pitch")
            self.design_variables.check_inside(self.design_variables.values(self.robot))
        if self.robot.base not in ("rail", "planar"):
            raise ValueError(f"the OCP supports base 'rail' or 'planar', got {self.robot.base!r}")

    @property
    def gravity_m_s2(self) -> float:
        return gravity_m_s2(self.gravity)

    def loss_model(self):
        """The simulator's `LossModel` describing the same joint losses and paw contact as the
        OCP (the single source of the compliant paw's parameters)."""
        from trajopt.sim.losses import LossModel

        if isinstance(self.losses, LossModel):
            return self.losses
        if self.losses == "calibrated":
            return LossModel.calibrated()
        # "urdf": the generator's joint dynamics, which the OlympusParams carry
        r = self.robot.ranges
        return LossModel(
            motor_damping_nms_per_rad=r.motor_damping_nms_per_rad,
            motor_friction_nm=r.motor_friction_nm,
            knee_damping_nms_per_rad=r.knee_damping_nms_per_rad,
            knee_friction_nm=r.knee_friction_nm,
            coulomb_velocity_rad_s=self.friction_smoothing_rad_s,
        )

    @property
    def stance(self) -> Stance:
        return self.phases[0]

    @property
    def flight(self) -> Flight:
        return self.phases[1]

    @property
    def landing(self) -> Landing | None:
        return self.phases[2] if len(self.phases) > 2 else None

    @property
    def flight_rows(self) -> slice | None:
        """The trajectory rows of a transcribed (RATTLE) flight that ends the jump, or None:
        its take-off knot (the stance's last, repeated with the flight's own torque) to
        touchdown."""
        if self.flight.closed_form or self.landing is not None:
            return None
        n = self.stance.knots + 1
        return slice(n, n + self.flight.knots + 1)

    def with_(self, **changes) -> JumpProblem:
        return replace(self, **changes)

    def with_spring(self, stiffness_n_per_m: float) -> JumpProblem:
        """The same problem on a robot whose knee spring has another stiffness."""
        if not (0.0 <= stiffness_n_per_m <= 1e5):
            raise ValueError(f"spring stiffness must be in [0, 1e5] N/m, got {stiffness_n_per_m}")
        spring = SpringModel(
            **{**self.robot.spring.__dict__, "stiffness_n_per_m": stiffness_n_per_m}
        )
        return replace(self, robot=self.robot.with_(spring=spring))
