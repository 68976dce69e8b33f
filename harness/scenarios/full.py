"""`full`: the procedure from boot to power off, with the tool change (skeleton, see below).

Boot, power on, servo on, registration, tool change (ball probe -> cutter: the operator swaps
the tool on the flange and selects it on the pendant, the PC keeps its calibration correction),
milling of the planned cavity with force-controlled velocity, retract, servo off, power off.

Not yet performed here: pin finding by ball-in-cone and registration from the found pins, and
the calibration check; the registration is taken from the plan and the true pose of the femur
block exactly as in the `mill` scenario, so the cavity errors measure milling alone.  That is
why `full` is not yet the default of `robodoc-emu run`.  The summary says so
(`registration: true_pose`).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import numpy as np
import simpy

from firmware.commands import MoveLinear, ServoOff, ServoOn
from firmware.milling import MillCavity
from harness.scenarios import register
from harness.scenarios.base import Operator, Scenario
from harness.scenarios.mill import APPROACH_SPEED_M_S, YAW_RAD, base_path, mill_metrics, plan


@register
class FullScenario(Scenario):
    name = "full"
    summary = ("the procedure: boot, power on, registration (from the true pose: pin finding "
               "not yet), tool change to the cutter, force-controlled milling, power off")

    def check(self, cfg: Any) -> None:
        base_path(cfg)  # the cavity fits the bone and the burr: ValueError naming the key
        cfg.plant.tool("cutter")

    def script(self, op: Operator) -> Generator[simpy.Event, Any, None]:
        cfg = op.system.cfg
        cavity, pose, settings = plan(cfg)
        start = tuple(float(v) for v in base_path(cfg)[0])
        op.phase("boot")
        yield from op.wait_event("nmt_start", timeout_s=5.0)
        yield op.wait(0.2)
        op.phase("power_on")
        op.press_power_button()
        yield from op.wait_event("power_on", timeout_s=1.0)
        op.command(ServoOn())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("registration")  # from the true pose (module docstring)
        op.phase("tool_change")
        op.change_tool("cutter")
        yield from op.wait_event("verb_done", timeout_s=5.0)
        yield op.wait(0.3)  # the arm settles under the heavier tool
        op.phase("approach")
        op.command(MoveLinear((*start, YAW_RAD, 0.0), speed_m_s=APPROACH_SPEED_M_S))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        yield op.wait(0.3)  # the tool settles: the mill verb tares the force here
        op.phase("mill")
        op.command(MillCavity(cavity, pose, settings, YAW_RAD))
        yield from op.wait_event("verb_done", timeout_s=1800.0)
        op.phase("retract")
        op.command(MoveLinear((start[0], start[1], start[2] + 0.03, YAW_RAD, 0.0),
                              speed_m_s=APPROACH_SPEED_M_S))
        yield from op.wait_event("verb_done", timeout_s=30.0)
        op.command(ServoOff())
        yield from op.wait_event("verb_done", timeout_s=5.0)
        op.phase("power_off")
        op.press_stop_button()
        yield from op.wait_event("relay_open", timeout_s=1.0)
        yield op.wait(0.2)

    def plots(self, system: Any, out_dir: Any) -> dict[str, str]:
        from harness.mill_plots import plot_mill

        cavity, pose, _ = plan(system.cfg)
        return plot_mill(system, out_dir, cavity, pose, base_path(system.cfg))

    def metrics(self, system: Any) -> dict[str, Any]:
        out = mill_metrics(system)
        changed = [e for e in system.events.events if e.kind == "tool_changed"]
        out["registration"] = "true_pose"
        out["tool"] = system.plant.tool
        if changed:
            # The PC's cutter offset against the plant's true one (nominal + mount error).
            tool = system.cfg.plant.tool(system.plant.tool)
            truth = np.asarray(tool.offset_m) + np.asarray(system.cfg.plant.errors.tool_offset_m)
            pc = np.asarray(changed[-1].details["tool_offset_m"])
            out["tool_offset_error_mm"] = float(np.linalg.norm(pc - truth) * 1e3)
        return out

    def summary_lines(self, metrics: dict[str, Any]) -> list[str]:
        """The one-screen summary of the procedure (besides outcome and files)."""
        m = metrics
        if "overcut_mm" not in m:
            return ["  the procedure did not reach milling"]
        return [
            "  registration: from the true pose (pin finding not yet performed)",
            f"  tool change: {m.get('tool')}, PC tool offset error "
            f"{m.get('tool_offset_error_mm', float('nan')):.3f} mm",
            f"  cavity: overcut {m['overcut_mm']:.2f} mm, undercut {m['undercut_mm']:.2f} mm, "
            f"RMS {m['cavity_rms_mm']:.2f} mm (targets: overcut and RMS <= 0.5 mm)",
            f"  milling: {m.get('mill_time_s', 0.0):.1f} s, peak force "
            f"{m.get('peak_force_n', 0.0):.1f} N (MaxForce {m['max_force_n']:.0f} N)",
        ]
