"""The physical world: robot mechanics, sensor physics and the contact workspace (no SimPy).

Public API: `Plant(cfg, rng)` with `advance_to(t_ns)`, amplifier inputs, encoders, the force
sensor's analog outputs, `truth()` and the cheap `probe()`; `PlantConfig` (frozen, every
default).  See docs/plant.md.
"""

from plant.config import JointSpec, PlantConfig
from plant.plant import Plant
from plant.truth import ContactInfo, Probe, Truth

__all__ = ["ContactInfo", "JointSpec", "Plant", "PlantConfig", "Probe", "Truth"]
