"""The joint step's kernel setting, ROBODOC_EMU_KERNEL, read and checked on its own.

`plant.joint_step` chooses its kernel by this setting on first use (not at import); the
command line calls `kernel_choice` first, so that a bad value is one line and exit code 2
instead of an error in the middle of a run.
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
