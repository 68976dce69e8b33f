"""End-effector calibration: the tool offset from one fixed point seen at several orientations.

Model (pivot calibration).  The PC locates the same physical point c (the post's top centre,
as a ball-centre position) at orientations R_i with its nominal tool offset t_0, while the true
offset is t_0 + e.  Every contact the PC records is then off by -R_i e (the orientation is fixed
during one search, and the plane and circle fits commute with a translation), so

    c_i = c - R_i e        ->    [ I  -R_i ] [c; e] = c_i       (3 equations per orientation)

solved for (c, e) by least squares.  e_z is separable from c_z only if the pitch varies (a
yaw turns R e about the vertical, leaving its vertical part alone): the fit refuses a rank below
6.  The fitted offset is t_0 + e, in the flange frame from the wrist centre W.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from firmware import kinematics as kin
from firmware.verbs import Verb, VerbContext, register


def pivot_fit(rotations: Sequence[np.ndarray], centres: Sequence[Sequence[float]]
              ) -> tuple[np.ndarray, np.ndarray, float]:
    """(c, e, RMS residual in m) of c_i = c - R_i e."""
    if len(rotations) != len(centres) or len(rotations) < 2:
        raise ValueError("need two or more orientations")
    a = np.vstack([np.hstack([np.eye(3), -np.asarray(r)]) for r in rotations])
    y = np.concatenate([np.asarray(c, dtype=float) for c in centres])
    x, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
    if rank < 6:
        raise ValueError(f"the orientations determine {rank} of 6 unknowns (vary the pitch)")
    res = (a @ x - y).reshape(-1, 3)
    return x[0:3], x[3:6], float(np.sqrt(np.mean(np.sum(res * res, axis=1))))


@register("calibrate_tool")
class CalibrateToolVerb(Verb):
    states = ("servo", "idle")

    def step(self, ctx: VerbContext) -> bool:
        c = self.command
        found = ctx.memory.centres[-c.count:] if c.count else list(ctx.memory.centres)
        rots = [kin.rotation(f.pose[3], f.pose[4]) for f in found]
        try:
            point, e, res = pivot_fit(rots, [f.centre_m for f in found])
        except ValueError as exc:
            return self.fail(str(exc))
        if res > c.max_residual_m:
            return self.fail(f"fit residual {res * 1e3:.3f} mm above "
                             f"{c.max_residual_m * 1e3:.3f} mm")
        t = tuple(float(a + b) for a, b in zip(ctx.kin.tool_offset_m, e, strict=True))
        ctx.kin = dataclasses.replace(ctx.kin, tool_offset_m=t)
        ctx.hal.report("tool_calibrated", tool_offset_m=list(t), correction_m=list(map(float, e)),
                       point_m=list(map(float, point)), residual_m=res, orientations=len(found))
        return True
