"""`pin-registration`: the three locator pins by ball-in-cone (paper 3.3), then registration.

Per pin the surgeon (the operator's hand through the plant's hand model, with the PC in
guiding mode) leads the ball to the end of the pin extender placed in the socket and teaches
it, removes the extender, leads the ball into the socket and teaches that; the PC seats the
ball by force control, checks the seat, asks for confirmation and backs away collecting the
point of contact.  The plan (pins in CT coordinates) is written as plan.json; registration
errors are judged against the plant's femur pose and pin seats.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import simpy

from firmware.commands import BallInCone, ConfirmSeat, FComply, IdentifyTool, Register
from harness.plan import Plan, default_cavity_ct, load
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.steps import StepFailed, failures, move_to, power_up, reports, run, shut_down
from plant.posed import apply, rotation_zyx


@dataclass(frozen=True)
class PinParams:
    """plan: a plan file (JSON/TOML; empty: made from the plant's pins); ct_noise_m: CT
    localisation noise of a made plan (RMS per axis); confirm: the surgeon's answer ("auto":
    refuse a suspect seat); socket_miss_m: how far beside the socket the surgeon leaves the
    ball (a large miss puts it on the flat head); guide_gain: linear guiding gain (m/s)/N;
    pins: how many pins to find (3 to register)."""

    plan: str = ""
    ct_noise_m: float = 0.0
    confirm: Literal["auto", "yes", "no"] = "auto"
    socket_miss_m: float = 0.0003
    guide_gain: float = 4e-3
    pins: int = 3

    def __post_init__(self) -> None:
        if self.ct_noise_m < 0.0 or self.ct_noise_m > 0.002:
            raise ValueError("ct_noise_m: in [0, 2 mm]")
        if not 0.0 <= self.socket_miss_m <= 0.005:
            raise ValueError("socket_miss_m: in [0, 5 mm]")
        if not 0.0 < self.guide_gain <= 0.01:
            raise ValueError("guide_gain: in (0, 0.01] (m/s)/N")
        if not 1 <= self.pins <= 3:
            raise ValueError("pins: 1 to 3")


def ct_to_base(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """The true CT-to-base transform (R, t) of the femur's pose."""
    pose = cfg.plant.femur.pose
    return np.asarray(rotation_zyx(*pose[3:6])), np.asarray(pose[0:3])


def make_plan(cfg: Any, rng: np.random.Generator, noise_m: float) -> Plan:
    """What planning software would output for this femur: seats from the pin model."""
    f = cfg.plant.femur
    rb = cfg.plant.tool("ball_probe").radius_m
    seat_h = rb / np.sin(f.socket_half_angle_rad) - f.socket_radius_m / np.tan(
        f.socket_half_angle_rad)
    pins = []
    for c, a in zip(f.pins_ct_m, f.pin_axes_ct, strict=True):
        a = np.asarray(a) / np.linalg.norm(a)
        p = np.asarray(c) + seat_h * a + rng.normal(0.0, noise_m, 3) if noise_m else \
            np.asarray(c) + seat_h * a
        pins.append(tuple(float(v) for v in p))
    cav = default_cavity_ct()
    return Plan(tuple(pins), cav[len(cav) // 2], (0.0, 0.0, 1.0), cav, noise_m)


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
        p = self.params
        system = op.system
        cfg = system.cfg
        if self.plan is None:
            self.plan = make_plan(cfg, system.rngs["scenario"], p.ct_noise_m)
        plant = system.plant_clock.sync()
        pins = plant.workspace.pins
        rb = cfg.plant.tool("ball_probe").radius_m
        ext = cfg.plant.femur.extender_length_m
        try:
            yield from power_up(op)
            first = np.asarray(pins[0].axis_point())
            yield from move_to(op, (*first[:2], first[2] + 0.06, 0.0, 0.0), 0.1)
            op.phase("identify_tool")
            yield from run(op, IdentifyTool(), 60.0)
            for i in range(p.pins):
                pin = pins[i]
                sock, axis = np.asarray(pin.axis_point()), np.asarray(pin.axis())
                seat = np.asarray(pin.seat_point(rb))
                op.phase(f"pin{i + 1}_extender")
                op.place_extender(i)
                end = sock + axis * (ext + rb)
                yield from move_to(op, (*(end + axis * 0.006), 0.0, 0.0), 0.05)
                yield from self.guide_to(op, end + axis * 0.0005)
                op.teach()
                yield from op.wait_event("taught", "PC", 2.0)
                yield from move_to(op, (*(end + axis * 0.01), 0.0, 0.0), 0.02)
                op.remove_extender(i)
                op.phase(f"pin{i + 1}_socket")
                side = np.cross(axis, [0.0, 1.0, 0.0])
                side /= np.linalg.norm(side)
                yield from move_to(op, (*(seat + axis * 0.005), 0.0, 0.0), 0.05)
                yield from self.guide_to(op, seat + axis * 0.0005 + side * p.socket_miss_m)
                op.teach()
                yield from op.wait_event("taught", "PC", 2.0)
                op.phase(f"pin{i + 1}_seat")
                yield from run(op, BallInCone(), 60.0)
                prompt = reports(system, "confirm_seat")[-1]
                accept = p.confirm == "yes" or (p.confirm == "auto" and not prompt["suspect"])
                op.phase(f"pin{i + 1}_{'accepted' if accept else 'refused'}")
                yield from run(op, ConfirmSeat(accept=accept), 60.0)
                yield from move_to(op, (*(seat + axis * 0.015), 0.0, 0.0), 0.02)
                if not accept:
                    break
            if len(reports(system, "pin_found")) >= 3:
                op.phase("register")
                yield from run(op, Register(self.plan.pins_ct_m, self.plan.cavity_centroid()),
                               5.0)
        except StepFailed:
            pass
        yield from shut_down(op)

    def guide_to(self, op: Operator, target: np.ndarray) -> Generator[simpy.Event, Any, None]:
        """The surgeon's hand leads the tool tip to `target`; the PC guides (linear gain)."""
        g = self.params.guide_gain
        op.hand_to(tuple(float(v) for v in target))
        yield from run(op, FComply(gains=(g, g, g, 0.0, 0.0, 0.0),
                                   deadband=(0.22, 0.22, 0.22, 0.0, 0.0, 0.0), v_max_m_s=0.01,
                                   duration_s=12.0, settle_s=0.5,
                                   settle_tol=(0.5, 0.5, 0.5, 1.0, 1.0, 1.0)), 30.0)
        op.hand_to(None)

    def write_files(self, system: Any, out_dir: Any) -> dict[str, str]:
        plan = getattr(self, "plan", None)
        if plan is None:
            return {}
        (Path(out_dir) / "plan.json").write_text(plan.to_json())
        return {"plan": "plan.json"}

    def metrics(self, system: Any) -> dict[str, Any]:
        return registration_metrics(system, getattr(self, "plan", None))


def registration_metrics(system: Any, plan: Plan | None) -> dict[str, Any]:
    """Pin errors against the plant's seats, registration against the femur's pose."""
    cfg = system.cfg
    truth = system.truth()
    out: dict[str, Any] = {"failures": failures(system),
                           "refused": len(reports(system, "seat_refused")),
                           "suspect_seats": sum(1 for r in reports(system, "confirm_seat")
                                                if r["suspect"])}
    found = reports(system, "pin_found")
    out["pin_errors_mm"] = [float(np.linalg.norm(np.asarray(f["centre_m"]) - np.asarray(
        truth.pin_seats_m[i])) * 1e3) for i, f in enumerate(found)]
    reg = reports(system, "registered")
    if reg and plan is not None:
        m = np.asarray(reg[-1]["ct_to_base"])
        r_true, t_true = ct_to_base(cfg)
        cav = np.asarray(plan.cavity_ct_m)
        est = cav @ m[:3, :3].T + m[:3, 3]
        true = np.array([apply(tuple(map(tuple, r_true)), t_true, c) for c in cav])
        out["registration"] = {"ct_to_base": reg[-1]["ct_to_base"],
                               "fre_mm": reg[-1]["fre_mm"],
                               "predicted_tre_mm": reg[-1]["predicted_tre_mm"]}
        out["fre_mm"] = reg[-1]["fre_mm"]
        out["predicted_tre_mm"] = reg[-1]["predicted_tre_mm"]
        out["tre_mm"] = float(np.max(np.linalg.norm(est - true, axis=1)) * 1e3)
        out["rotation_error_deg"] = float(np.degrees(np.arccos(np.clip(
            (np.trace(m[:3, :3].T @ r_true) - 1.0) / 2.0, -1.0, 1.0))))
        out["translation_error_mm"] = float(np.linalg.norm(m[:3, 3] - t_true) * 1e3)
    return out
