"""The physical world: robot mechanics, sensor physics and the contact environment (no SimPy)."""
