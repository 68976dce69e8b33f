"""`full`: the procedure of the paper's section 1.1, from boot to power off (the default run).

Boot, power on, servo on; with the ball probe: tool identification, the three locator pins by
ball-in-cone (the surgeon guides the ball to each pin, the robot seats it by force control),
registration of the plan's CT pins to the pins found (the PC's `register`), a calibration
check (the post's top touched with the probe level and tilted two ways: the heights must agree
within `CAL_CHECK_TOL_M`, a wrong tool model moves them apart); the tool change (ball probe ->
cutter, the PC keeps its calibration); milling of the planned cavity with force-controlled
velocity, placed by the registration the PC found (not the true pose); retract, home, servo
off, power off.  A refused seat, a failed step or a failed calibration check ends the
procedure before the cutter goes near the bone.

A force pause of any step (the SP's pause threshold: motion frozen, the PC's automatic
back-off) is recovered as the paper's kind 1 (section 2.0): the surgeon takes away what is in
the robot's way (a retractor left in the work cell) and types `Recover(1)`: the PC returns
to the interruption point and continues the step (`steps.recover_pause`).  A second pause of
the same step, or a recovery the PC refuses (the back-off failed, nothing to resume), fails
the step: the procedure ends, the pause is cleared if the PC allows it, and the robot goes
home and powers off (`steps.shut_down`).

The plan (written as plan.json) holds the pins' CT coordinates, and as its cavity the milled
box's corners and centre; cavity errors are judged in the true femur (`plant.femur.pose`),
registration errors against the femur's true pose and pin seats (plant ground truth).
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import simpy

from firmware.commands import PointOfContact
from firmware.milling import MillCavity
from harness.plan import Plan, load
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.mill import (
    APPROACH_SPEED_M_S,
    YAW_RAD,
    cut_errors,
    mill_metrics,
    plan,
)
from harness.scenarios.pin_registration import PinParams
from harness.scenarios.pins import find_pins, make_plan, registration_metrics, write_plan
from harness.scenarios.point_of_contact import post_geometry
from harness.scenarios.steps import (
    StepFailed,
    approach_and_mill,
    failures,
    move_to,
    power_up,
    reports,
    run,
    shut_down,
)

# Calibration check: (yaw, pitch) of the probe at each touch of the post's top (rad).  A tool
# offset error e across the tool moves a tilted touch's height by about e sin(pitch) (0.34 e)
# from the level one, along the tool by e (1 - cos(pitch)) (0.06 e).
CAL_CHECK_POSES = ((0.0, 0.0), (0.0, 0.35), (YAW_RAD, 0.35))
CAL_CHECK_TOL_M = 1.0e-4          # the heights must agree this well
# Each touch starts this far above the top: the guarded move's travel.  A mount error e moves a
# tilted touch's start by at most e (sin + 1 - cos)(0.35) = 0.40 e, so 2 mm clears errors up
# to 5 mm (eight times the 0.6 mm the check must catch).
CAL_CHECK_CLEARANCE_M = 0.002
# The joint move home after the procedure: the joints' own limits (free space, the tool clear
# above the bone after the retract).
HOME_SPEED_FRACTION = 1.0
# Force pauses of one step the surgeon recovers before giving the step up: one (a second
# pause with the way cleared points at the robot, not at an obstacle).
PAUSE_RECOVERIES = 1


def cavity_plan(cfg: Any, base: Plan) -> Plan:
    """`base` with the milled cavity (corners and centre, CT frame) as its cavity."""
    cavity, _, _ = plan(cfg)
    lo, hi = np.asarray(cavity.lo_m), np.asarray(cavity.hi_m)
    corners = [tuple(float((lo, hi)[b >> a & 1][a]) for a in range(3)) for b in range(8)]
    centre = tuple(float(v) for v in 0.5 * (lo + hi))
    return replace(base, cavity_ct_m=(*corners, centre), implant_position_ct_m=centre)


@register
class FullScenario(Scenario):
    name = "full"
    summary = ("the procedure (default run): power on, the three pins by ball-in-cone, "
               "registration, calibration check, tool change, force-controlled milling with "
               "the registration found, power off")
    Params = PinParams
    # Every phase the script can mark, in the order of a run (fault triggers are checked
    # against it: a misspelt phase is refused instead of never firing).
    phases = ("boot", "power_on", "identify_tool",
              *(f"pin{i}_{step}" for i in (1, 2, 3)
                for step in ("extender", "socket", "seat", "accepted", "refused")),
              "register", "stopped_pins_missing",
              *(f"calibration_check_{k}" for k in range(len(CAL_CHECK_POSES))),
              "calibration_check_passed", "calibration_check_failed",
              "stopped_calibration_check", "tool_change", "stopped_tool_change",
              "approach", "mill", "retract", "retreat", "home", "power_off")
    # No recovery from a safe stop: the run ends this long after it (a stop while milling
    # would otherwise leave the script waiting for the mill verb until max_sim_s).
    observe_after_stop_s = 2.5

    def configure(self, cfg: Any) -> Any:
        # A plan file is read and validated before the run (a bad file: exit 2, not a crash).
        self.plan: Plan | None = load(Path(self.params.plan)) if self.params.plan else None
        return cfg

    def check(self, cfg: Any) -> None:
        plan(cfg)  # the cavity fits the bone: ValueError naming the key
        cfg.plant.tool("cutter")
        if self.params.pins < 3:
            raise ValueError("scenario.pins: the procedure registers to three pins")

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        system = op.system
        cfg = system.cfg
        self.plan = cavity_plan(cfg, self.plan or make_plan(
            cfg, system.rngs["scenario"], self.params.ct_noise_m))
        clear = False
        op.pause_recoveries = PAUSE_RECOVERIES
        try:
            yield from power_up(op)
            clear = yield from self.procedure(op)
        except StepFailed:
            pass  # recorded in the events (and the summary): shut down
        yield from shut_down(op, retreat=not clear, home_speed_fraction=HOME_SPEED_FRACTION)

    def procedure(self, op: Operator) -> Generator[simpy.Event, Any, bool]:
        """Pins, registration, calibration check, tool change, milling; returns early (a
        phase `stopped_...` says why) when the cutter must not go near the bone.  True when
        it milled and retracted (the tool is clear above the bone)."""
        system = op.system
        cavity, _, settings = plan(system.cfg)
        assert self.plan is not None
        if not (yield from find_pins(op, self.plan, self.params)):
            op.phase("stopped_pins_missing")
            return False
        if not (yield from self.calibration_check(op)):
            op.phase("stopped_calibration_check")
            return False
        if not (yield from self.tool_change(op, self.path_start(system, 0.03))):
            op.phase("stopped_tool_change")
            return False
        # The mill verb places the path by the PC's registration (ct_pose None); the
        # approach goes where the registration the PC reported puts the path's start.
        yield from approach_and_mill(op, MillCavity(cavity, None, settings, YAW_RAD),
                                     self.path_start(system), APPROACH_SPEED_M_S)
        return True

    def tool_change(self, op: Operator, above_m: tuple[float, float, float]
                    ) -> Generator[simpy.Event, Any, bool]:
        """The ball probe to `above_m` (base frame: above the cut path's start), the cutter
        mounted there and selected on the pendant; True if the PC took the change (a force
        pause of it recovered as any step's, `steps.run`)."""
        op.phase("tool_change")
        yield from move_to(op, (*above_m, YAW_RAD, 0.0), APPROACH_SPEED_M_S)
        try:
            yield from run(op, op.mount_tool("cutter"), 5.0)
        except StepFailed:
            return False
        return True

    def calibration_check(self, op: Operator) -> Generator[simpy.Event, Any, bool]:
        """The post's top touched from above (point of contact, paper 3.1) with the ball
        probe level and tilted; True if the heights the PC measured agree."""
        cfg = op.system.cfg
        axis, _, top = post_geometry(cfg)
        r = cfg.plant.tool("ball_probe").radius_m
        start = np.array([axis[0], axis[1], top + r + CAL_CHECK_CLEARANCE_M])
        for k, (yaw, pitch) in enumerate(CAL_CHECK_POSES):
            op.phase(f"calibration_check_{k}")
            yield from move_to(op, (*start[:2], start[2] + 0.01, yaw, pitch), 0.1)
            yield from move_to(op, (*start, yaw, pitch), 0.02)
            yield from run(op, PointOfContact((0.0, 0.0, -1.0)), 60.0)
        spread = calibration_spread_m(op.system)
        ok = spread is not None and spread <= CAL_CHECK_TOL_M
        op.phase(f"calibration_check_{'passed' if ok else 'failed'}")
        # Up and level, keeping the last touch's yaw (the milling's, YAW_RAD): no turn in place
        yield from move_to(op, (*start[:2], start[2] + 0.03, CAL_CHECK_POSES[-1][0], 0.0), 0.1)
        return ok

    @staticmethod
    def path_start(system: Any, above_m: float = 0.0) -> tuple[float, float, float]:
        """The cut path's first waypoint where the PC's reported registration puts it."""
        from firmware.milling import path_of

        cavity, _, s = plan(system.cfg)
        m = np.asarray(reports(system, "registered")[-1]["ct_to_base"])
        p = m[:3, :3] @ np.asarray(path_of(cavity, s)[0]) + m[:3, 3]
        return float(p[0]), float(p[1]), float(p[2] + above_m)

    def write_files(self, system: Any, out_dir: Any) -> dict[str, str]:
        return write_plan(getattr(self, "plan", None), out_dir)

    def plots(self, system: Any, out_dir: Any) -> dict[str, str]:
        from firmware.milling import path_of
        from harness.mill_plots import plot_mill
        from harness.pin_plots import plot_pins
        from harness.scenarios.mill import bone_box_ct

        cavity, pose, s = plan(system.cfg)
        files = plot_mill(system, out_dir, cavity, pose, np.asarray(path_of(cavity, s)),
                          *bone_box_ct(system.cfg))
        files.update(plot_pins(system, out_dir))
        return files

    def metrics(self, system: Any) -> dict[str, Any]:
        out = registration_metrics(system, getattr(self, "plan", None))
        out["failures"] = failures(system)
        spread = calibration_spread_m(system)
        if spread is not None:
            out["calibration_check_mm"] = spread * 1e3
        if _milled(system):
            out.update(mill_metrics(system))
        out["tool"] = system.plant.tool
        changed = [e for e in system.events.events if e.kind == "tool_changed"]
        if changed:
            # The PC's cutter offset against the plant's true one (nominal + mount error).
            tool = system.cfg.plant.tool(system.plant.tool)
            truth = np.asarray(tool.offset_m) + np.asarray(system.cfg.plant.errors.tool_offset_m)
            pc = np.asarray(changed[-1].details["tool_offset_m"])
            out["tool_offset_error_mm"] = float(np.linalg.norm(pc - truth) * 1e3)
        return out

    def overcut_mm(self, system: Any) -> float | None:
        # Judged whenever the plant removed bone, whatever the PC reported: the milled cavity
        # in the true femur.
        return cut_errors(system).overcut_mm if system.plant.bone_swept() else None

    def undercut_mm(self, system: Any) -> float | None:
        # Judged once the PC accepted the mill verb (before it, nothing was meant to be cut).
        return cut_errors(system).undercut_mm if _milled(system) else None

    def summary_lines(self, metrics: dict[str, Any]) -> list[str]:
        """The one-screen summary of the procedure (besides outcome and files)."""
        m = metrics
        nan = float("nan")
        pins = ", ".join(f"{e:.3f}" for e in m.get("pin_errors_mm", [])) or "none found"
        lines = [f"  pins found: {len(m.get('pin_errors_mm', []))} of 3, errors {pins} mm"]
        if "tre_mm" in m:
            lines.append(f"  registration: FRE {m['fre_mm']:.3f} mm, TRE at the cavity "
                         f"{m['tre_mm']:.3f} mm (predicted {m['predicted_tre_mm']:.3f}), "
                         f"rotation {m['rotation_error_deg']:.3f} deg, translation "
                         f"{m['translation_error_mm']:.3f} mm")
        if "calibration_check_mm" in m:
            lines.append(f"  calibration check: post top heights {m['calibration_check_mm']:.3f}"
                         f" mm apart, level vs tilted (tolerance {CAL_CHECK_TOL_M * 1e3:.2f} mm)")
        if "overcut_mm" not in m or "mill_time_s" not in m:
            lines.append("  the procedure did not reach milling")
        else:
            lines += [
                f"  tool change: {m.get('tool')}, PC tool offset error "
                f"{m.get('tool_offset_error_mm', nan):.3f} mm",
                f"  cavity: overcut {m['overcut_mm']:.2f} mm, undercut {m['undercut_mm']:.2f} "
                f"mm, RMS {m['cavity_rms_mm']:.2f} mm (targets: overcut and RMS <= 0.5 mm)",
                f"  milling: {m['mill_time_s']:.1f} s, peak force "
                f"{m.get('peak_force_n', 0.0):.1f} N (MaxForce {m['max_force_n']:.0f} N)",
            ]
        for f in m.get("failures", []):
            lines.append(f"  failed: {f}")
        return lines


def _milled(system: Any) -> bool:
    """True once the PC accepted the mill verb (its plan is on the console)."""
    return any(e.kind == "mill_plan" for e in system.events.events)


def calibration_spread_m(system: Any) -> float | None:
    """Largest difference (m) of the post-top heights of the check's contacts from the first
    (level) one, as the PC reported them (None: the check did not finish)."""
    found = reports(system, "point_of_contact")[-len(CAL_CHECK_POSES):]
    if len(found) < len(CAL_CHECK_POSES):
        return None
    z = [f["point_m"][2] for f in found]
    return float(max(abs(v - z[0]) for v in z[1:]))
