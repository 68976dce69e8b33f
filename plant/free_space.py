"""The free-space bound: how far the joints may move before anything can touch the tool.

After a contact scan finds nothing near the rigid tool point, the clearance it reports holds
while the tool point moves less than that; the tool point's displacement is bounded by each
joint's motion times its lever arm to the tool, so `Plant._step` can skip the tool's
kinematics and contact queries entirely while that bound stays below the clearance.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class FreeCube(NamedTuple):
    """Free space around the joint positions q0..q4 of the last scan: while the bound
    lever0 |dq0| + lever1 |dq1| + |dq2| + lever_tool (|dq3| + |dq4|) stays below clear_m
    and the workspace keeps `version`, nothing can touch the tool."""

    q0: float
    q1: float
    q2: float
    q3: float
    q4: float
    clear_m: float
    lever0_m: float
    lever1_m: float
    lever_tool_m: float
    version: int


NO_FREE = FreeCube(0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1)  # negative size


def free_cube(q: list[float], l1_m: float, l2_m: float, tool_offset_m: tuple[float, ...],
              clear_m: float, version: int) -> FreeCube:
    """The bound around joint positions q for a clearance (m) of the rigid tool point: lever
    arms from the base axis (l1 + l2 + |t|), the elbow (l2 + |t|) and the wrist (|t|) to the
    tool point, each rounded up."""
    lt = math.sqrt(sum(t * t for t in tool_offset_m)) * (1.0 + 1e-9)
    la1 = l2_m * (1.0 + 1e-9) + lt
    return FreeCube(q[0], q[1], q[2], q[3], q[4], clear_m, l1_m * (1.0 + 1e-9) + la1, la1, lt,
                    version)
