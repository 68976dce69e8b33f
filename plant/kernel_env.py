"""The joint step's kernel setting, ROBODOC_EMU_KERNEL, read and checked on its own.

Kept apart from `plant.joint_step` (which compiles the step when it is imported) so that the
command line can refuse a bad value with one line before anything imports the plant.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

ENV_VAR = "ROBODOC_EMU_KERNEL"
CHOICES = ("auto", "numba", "python")


class KernelChoiceError(ValueError):
    """ROBODOC_EMU_KERNEL holds a value that names no kernel."""


def kernel_choice(environ: Mapping[str, str] = os.environ) -> str:
    """The kernel asked for: "auto" (unset), "numba" or "python" (any case); anything else
    raises KernelChoiceError naming the variable and its value."""
    value = environ.get(ENV_VAR, "auto")
    choice = value.lower()
    if choice not in CHOICES:
        raise KernelChoiceError(f"{ENV_VAR}={value!r} is not one of {', '.join(CHOICES)}")
    return choice
