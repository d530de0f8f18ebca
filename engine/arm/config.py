"""The arm model's configuration: the field, the senses, the timing and the body, chosen once
(docs/model.md section 13). The timing parameters are the e-puck's declarations
(engine/params.py: visual and proprioceptive delay, integration window), so every front end
offers the same ranges for both bodies; the arm's own numbers are declared here with theirs."""

from __future__ import annotations

from dataclasses import dataclass, field

from engine.arm.body import BodyParams
from engine.arm.reach_field import ReachSpace
from engine.arm.senses import SenseModel
from engine.boost import BoostParams
from engine.params import TIMING, Param

TUNING = Param(
    "tuning", 10.0, 2.5, 30.0,
    doc="a sense's input width over its standard deviation (engine/arm/reach_field.py); below 2.5 the narrowest input spans less than a cell",
)
HAND_SPEED = Param("hand_speed_m_s", 0.15, 0.02, 1.0, "m/s", doc="the servo's top palm speed")
ARM: dict[str, Param] = {p.name: p for p in (TUNING, HAND_SPEED)}


@dataclass(frozen=True)
class ArmConfig:
    dt: float = 0.02
    # the field: the e-puck field's tau, resting level and kernel (2 cells wide, amplitude 6) per
    # axis; the global inhibition scaled so a 2-D peak (about 20 cells above threshold) inhibits as
    # much as the paper's 1-D one (about 4 cells at -0.5 each): -0.5 * 4 / 20
    tau_s: float = 0.1
    h: float = -5.0
    excitation: float = 6.0
    excitation_sigma_cells: float = 2.0
    global_inhibition: float = -0.1
    space: ReachSpace = ReachSpace()
    # the senses' inputs: the e-puck's cue amplitude (4: one alone stays below threshold, the
    # boost lifts it, two that agree form a peak)
    cue_amplitude: float = 4.0
    tuning: float = TUNING.default
    # the boost stops 0.5 short of the threshold (-h = 5): on 4,600 cells a boost that crosses
    # it alone lifts the empty field at once and global inhibition makes it ring; any input of
    # at least 0.5 (an eighth of a cue) still crosses
    boost: BoostParams = BoostParams(ceiling=4.5)
    senses: SenseModel = field(default_factory=SenseModel.van_beers)
    # the servo: the palm moves straight toward the goal, at most this fast (the e-puck's top
    # speed is 0.13 m/s: the same order, so the 0.5 s window means the same distance)
    hand_speed_m_s: float = HAND_SPEED.default
    servo_gain: float = 4.0  # 1/s: the palm slows down over the last 4 cm
    max_joint_rate: float = 3.0  # rad/s
    visual_delay_s: float = TIMING["visual_delay_s"].default
    proprio_delay_s: float = TIMING["proprio_delay_s"].default
    window_s: float = TIMING["window_s"].default
    body: BodyParams = BodyParams()

    def __post_init__(self) -> None:
        for name, param in {**TIMING, **ARM}.items():
            param.check(getattr(self, name))
        if not 0.0 < self.dt < self.tau_s:
            raise ValueError(f"dt: must lie in (0, tau_s = {self.tau_s}), got {self.dt}")
        if self.body.dt != self.dt:
            raise ValueError(f"body.dt: must equal dt ({self.dt}), got {self.body.dt}")
