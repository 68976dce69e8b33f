"""Hardware models: SimPy processes for the boards and the wires between them."""
