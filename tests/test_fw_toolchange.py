"""Tool change on the PC: the new tool's nominal offset plus the calibration's correction."""

from __future__ import annotations

import numpy as np
import pytest
from fakehal import FakeBoardHal

from firmware import kinematics as kin
from firmware.toolchange import ChangeTool, ChangeToolVerb

PROBE = (0.0, 0.0, 0.25)
CUTTER = (0.0, 0.0, 0.28)


class Ctx:
    def __init__(self, offset) -> None:
        self.kin = kin.KinematicParams(tool_offset_m=offset)
        self.tool_name = "ball_probe"
        self.tool_nominal_m = PROBE
        self.hal = FakeBoardHal()


@pytest.mark.parametrize("error", [(0.0, 0.0, 0.0), (4e-4, -2e-4, 1e-3)])
def test_tool_change_keeps_the_calibrated_mount_error(error):
    """Calibrated probe = nominal + e; after the change the PC's cutter offset is the cutter's
    nominal + e, so the PC's tool point is the true one of a cutter in the same mount."""
    ctx = Ctx(tuple(np.add(PROBE, error)))
    assert ChangeToolVerb(ChangeTool("cutter", CUTTER)).step(ctx)
    assert ctx.kin.tool_offset_m == pytest.approx(np.add(CUTTER, error), abs=1e-15)
    assert ctx.tool_name == "cutter" and ctx.tool_nominal_m == CUTTER
    q = (0.3, 1.1, 0.35, 1.0, 0.2)
    truth = kin.fk(q, kin.KinematicParams(tool_offset_m=tuple(np.add(CUTTER, error))))
    assert kin.fk(q, ctx.kin)[:3] == pytest.approx(truth[:3], abs=1e-12)
    # And back to the probe: the correction survives the round trip.
    ChangeToolVerb(ChangeTool("ball_probe", PROBE)).step(ctx)
    assert ctx.kin.tool_offset_m == pytest.approx(np.add(PROBE, error), abs=1e-15)
