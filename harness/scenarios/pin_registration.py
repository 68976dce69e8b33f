"""`pin-registration`: the three locator pins by ball-in-cone (paper 3.3), then registration.

Per pin the surgeon (the operator's hand through the plant's hand model, with the PC in
guiding mode) leads the ball to the end of the pin extender placed in the socket and teaches
it, removes the extender, leads the ball into the socket and teaches that; the PC seats the
ball by force control, checks the seat, asks for confirmation and backs away collecting the
point of contact (the step `harness.scenarios.pins.find_pins`).  The plan (pins in CT
coordinates) is written as plan.json; registration errors are judged against the plant's
femur pose and pin seats.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import simpy

from harness.plan import Plan, load
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.pins import PinSearch, find_pins, make_plan, registration_metrics, write_plan
from harness.scenarios.steps import StepFailed, power_up, shut_down


@dataclass(frozen=True)
class PinParams(PinSearch):
    """plan: a plan file (JSON/TOML; empty: made from the plant's pins); ct_noise_m: CT
    localisation noise of a made plan (RMS per axis); confirm: the surgeon's answer ("auto":
    refuse a suspect seat); socket_miss_m: how far beside the socket the surgeon leaves the
    ball (a large miss puts it on the flat head); guide_gain: linear guiding gain (m/s)/N;
    pins: how many pins to find (3 to register)."""

    plan: str = ""
    ct_noise_m: float = 0.0

    def __post_init__(self) -> None:
        if self.ct_noise_m < 0.0 or self.ct_noise_m > 0.002:
            raise ValueError("ct_noise_m: in [0, 2 mm]")
        super().__post_init__()


@register
class PinRegistrationScenario(Scenario):
    name = "pin-registration"
    summary = ("find the three locator pins by ball-in-cone, register CT to robot; metrics: "
               "pin errors, FRE, TRE at the cavity, predicted TRE")
    Params = PinParams

    def configure(self, cfg: Any) -> Any:
        # A plan file is read and validated before the run (a bad file: exit 2, not a crash).
        self.plan: Plan | None = load(Path(self.params.plan)) if self.params.plan else None
        return cfg

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        system = op.system
        if self.plan is None:
            self.plan = make_plan(system.cfg, system.rngs["scenario"], self.params.ct_noise_m)
        try:
            yield from power_up(op)
            yield from find_pins(op, self.plan, self.params)
        except StepFailed:
            pass
        yield from shut_down(op)

    def write_files(self, system: Any, out_dir: Any) -> dict[str, str]:
        return write_plan(getattr(self, "plan", None), out_dir)

    def metrics(self, system: Any) -> dict[str, Any]:
        return registration_metrics(system, getattr(self, "plan", None))
