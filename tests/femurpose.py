"""Random femur poses for the registration tests (reachable, pins tilted up to 20 degrees)."""

from __future__ import annotations

import math

import numpy as np


def random_femur(rng: np.random.Generator) -> tuple[tuple[str, object], ...]:
    """Overrides (as a scenario file's [set] table gives them) placing the femur block and
    tilting its pins at random."""
    pose = (rng.uniform(0.52, 0.60), rng.uniform(-0.08, 0.08), rng.uniform(0.08, 0.12),
            rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(-0.6, 0.6))
    axes = []
    for _ in range(3):
        tilt, az = math.radians(rng.uniform(0.0, 20.0)), rng.uniform(0.0, 2.0 * math.pi)
        axes.append([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az),
                     math.cos(tilt)])
    return (("plant.femur.pose", list(pose)), ("plant.femur.pin_axes_ct", axes))
