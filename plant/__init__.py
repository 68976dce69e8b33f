"""The physical world: robot mechanics, sensor physics and the contact environment (no SimPy).

Public API: `Plant(cfg, rng)` with `advance_to(t_ns)`, amplifier inputs, encoders, the force
sensor's analog outputs, `truth()` and the cheap `probe()`; `PlantConfig` (frozen, every
default).  See docs/plant.md.
"""

from plant.config import JointSpec, PlantConfig
from plant.plant import ContactInfo, Plant, Probe, Truth

__all__ = ["ContactInfo", "JointSpec", "Plant", "PlantConfig", "Probe", "Truth"]
