"""Pin finding and registration as a reusable step: ball-in-cone on each locator pin (paper
3.3), then the paired-point registration of the plan to the robot.

`find_pins` is the step a procedure calls (`pin-registration` alone, or a full procedure before
milling); `make_plan` is what planning software outputs for the plant's femur when no plan
file is given; `registration_metrics` judges the run by the plant's ground truth (the femur's
pose and the pins' seats), never by the PC's belief.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import simpy

from firmware.commands import BallInCone, ConfirmSeat, FComply, IdentifyTool, Register
from harness.plan import Plan, default_cavity_ct
from harness.scenarios.base import Operator
from harness.scenarios.steps import failures, move_to, reports, run
from plant.posed import apply, rotation_zyx

# The lateral check pushes with twice the firmware's default gain for half its time: the same
# gain x time, so a ball on a flat spot slides as far (about 0.36 mm > suspect 0.3 mm) and a
# seated one gives as much (1 N / 2e4 N/m shaft: 0.05 mm, time constant 1 / (G k) = 62 ms);
# T G k = 0.0182 x 8e-4 x 2e4 = 0.29, stable (docs/force-control.md).
LATERAL_CHECK_GAIN = 8e-4
LATERAL_CHECK_S = 0.75


@dataclass(frozen=True)
class PinSearch:
    """confirm: the surgeon's answer ("auto": refuse a suspect seat); socket_miss_m: how far
    beside the socket the surgeon leaves the ball (a large miss puts it on the flat head);
    guide_gain: linear guiding gain (m/s)/N; pins: how many pins to find (3 to register)."""

    confirm: Literal["auto", "yes", "no"] = "auto"
    socket_miss_m: float = 0.0003
    guide_gain: float = 4e-3
    pins: int = 3

    def __post_init__(self) -> None:
        if not 0.0 <= self.socket_miss_m <= 0.005:
            raise ValueError("socket_miss_m: in [0, 5 mm]")
        if not 0.0 < self.guide_gain <= 0.01:
            raise ValueError("guide_gain: in (0, 0.01] (m/s)/N")
        if not 1 <= self.pins <= 3:
            raise ValueError("pins: 1 to 3")


def find_pins(op: Operator, plan: Plan, params: PinSearch
              ) -> Generator[simpy.Event, Any, bool]:
    """Find the femur's locator pins by ball-in-cone and register the plan to the robot.

    Signature stable: `registered = yield from find_pins(op, plan, params)`.

    Before: the robot powered and servoed (`steps.power_up`), the ball probe on the flange, no
    pin extender placed.  Steps: move 6 cm above the first pin, identify the tool's gravity
    (`IdentifyTool`, phase ``identify_tool``); for each of the first `params.pins` pins: the
    extender placed, the surgeon guides the ball onto its end and teaches the normal
    (``pinN_extender``), the extender removed, the surgeon guides the ball into the socket and
    teaches the centre (``pinN_socket``), `BallInCone` seats it (``pinN_seat``), the surgeon
    answers the confirmation prompt (``pinN_accepted``/``pinN_refused``; a refusal ends the
    loop) and the tool leaves 15 mm along the pin's axis.  With three pins found: `Register`
    with `plan.pins_ct_m` and the cavity's centroid (phase ``register``).

    After: the tool 15 mm out of the last pin visited along its axis.  Returns True when the PC
    reported a registration.  A command that fails raises `steps.StepFailed`: the caller
    records it and shuts down.  The surgeon's hand is led by where the pins are (the surgeon
    sees them); the PC learns only what is taught and what it measures.
    """
    system = op.system
    cfg = system.cfg
    pins = system.plant.workspace.pins  # fixed geometry: no plant sync (it would add a step)
    rb = cfg.plant.tool("ball_probe").radius_m
    ext = cfg.plant.femur.extender_length_m
    first = np.asarray(pins[0].axis_point())
    yield from move_to(op, (*first[:2], first[2] + 0.06, 0.0, 0.0), 0.1)
    op.phase("identify_tool")
    yield from run(op, IdentifyTool(), 60.0)
    for i in range(params.pins):
        pin = pins[i]
        sock, axis = np.asarray(pin.axis_point()), np.asarray(pin.axis())
        seat = np.asarray(pin.seat_point(rb))
        op.phase(f"pin{i + 1}_extender")
        op.place_extender(i)
        end = sock + axis * (ext + rb)
        yield from move_to(op, (*(end + axis * 0.006), 0.0, 0.0), 0.05)
        yield from guide_to(op, end + axis * 0.0005, params.guide_gain)
        op.teach()
        yield from op.wait_event("taught", "PC", 2.0)
        yield from move_to(op, (*(end + axis * 0.01), 0.0, 0.0), 0.02)
        op.remove_extender(i)
        op.phase(f"pin{i + 1}_socket")
        side = np.cross(axis, [0.0, 1.0, 0.0])
        side /= np.linalg.norm(side)
        yield from move_to(op, (*(seat + axis * 0.005), 0.0, 0.0), 0.05)
        yield from guide_to(op, seat + axis * 0.0005 + side * params.socket_miss_m,
                            params.guide_gain)
        op.teach()
        yield from op.wait_event("taught", "PC", 2.0)
        op.phase(f"pin{i + 1}_seat")
        yield from run(op, BallInCone(lateral_gain=LATERAL_CHECK_GAIN,
                                      wiggle_s=LATERAL_CHECK_S), 60.0)
        prompt = reports(system, "confirm_seat")[-1]
        accept = params.confirm == "yes" or (params.confirm == "auto" and not prompt["suspect"])
        op.phase(f"pin{i + 1}_{'accepted' if accept else 'refused'}")
        yield from run(op, ConfirmSeat(accept=accept), 60.0)
        yield from move_to(op, (*(seat + axis * 0.015), 0.0, 0.0), 0.02)
        if not accept:
            break
    if len(reports(system, "pin_found")) < 3:
        return False
    op.phase("register")
    yield from run(op, Register(plan.pins_ct_m, plan.cavity_centroid()), 5.0)
    return True


def guide_to(op: Operator, target: np.ndarray, gain: float
             ) -> Generator[simpy.Event, Any, None]:
    """The surgeon's hand leads the tool tip to `target` (base frame, m); the PC guides with
    the linear gain `gain` (m/s)/N."""
    op.hand_to(tuple(float(v) for v in target))
    yield from run(op, FComply(gains=(gain, gain, gain, 0.0, 0.0, 0.0),
                               deadband=(0.22, 0.22, 0.22, 0.0, 0.0, 0.0), v_max_m_s=0.01,
                               duration_s=12.0, settle_s=0.5,
                               settle_tol=(0.5, 0.5, 0.5, 1.0, 1.0, 1.0)), 30.0)
    op.hand_to(None)


def ct_to_base(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """The true CT-to-base transform (R, t) of the femur's pose."""
    pose = cfg.plant.femur.pose
    return np.asarray(rotation_zyx(*pose[3:6])), np.asarray(pose[0:3])


def write_plan(plan: Plan | None, out_dir: Any) -> dict[str, str]:
    """The plan a run used as `plan.json` in `out_dir` (nothing before the script made it)."""
    if plan is None:
        return {}
    (Path(out_dir) / "plan.json").write_text(plan.to_json())
    return {"plan": "plan.json"}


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
