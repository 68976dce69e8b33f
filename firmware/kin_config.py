"""The PC's nominal kinematic parameters (`KinematicParams`), apart from the kinematics
(`firmware.kinematics`, which re-exports it): mypyc compiles the kinematics, and a compiled
dataclass keeps only erased annotations, which the harness's configuration tree reads to
convert `--set` values (harness/config.py; as firmware/pc_config.py)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class KinematicParams:
    """Nominal geometry: link lengths, tool offset in the flange frame from W, elbow branch."""

    l1_m: float = 0.425
    l2_m: float = 0.375
    tool_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.25)
    elbow: int = 1  # +1: theta2 > 0, -1: theta2 < 0
    # Static droop of the quill below the Z motor's position: the weight the Z joint carries
    # over its compliance (drawing values: gravity load / joint stiffness).  q[2] is what the
    # primary (motor) encoder says; the wrist is this much lower.
    z_sag_m: float = 0.0

    def __post_init__(self) -> None:
        if not (self.l1_m > 0 and self.l2_m > 0):
            raise ValueError(f"l1_m, l2_m: link lengths must be > 0, got {self.l1_m}, {self.l2_m}")
        if self.elbow not in (1, -1):
            raise ValueError(f"elbow: +1 or -1, got {self.elbow}")
