"""The surgical plan (ORTHODOC's output) the robot registers to: a JSON or TOML file.

    {
      "format": "robodoc-plan/1",
      "pins_ct_m": [[x, y, z], [x, y, z], [x, y, z]],   # ball-probe seat of each pin, CT frame
      "pin_localisation_noise_m": 0.0,                  # what the planner added (informative)
      "implant": {"position_ct_m": [x, y, z], "axis_ct": [x, y, z]},
      "cavity_ct_m": [[x, y, z], ...]                   # points of the planned cavity, CT frame
    }

CT frame: origin at the centre of the bone block's top face, z out of the bone, metres.  The
pins' coordinates are where the ball probe seats as planning software computes it from the pin
model (head centre + seat height along the pin axis), plus the CT localisation noise.
`load` validates and names the bad key; `to_json` writes what a run used (`plan.json`).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harness.errors import UsageError

FORMAT = "robodoc-plan/1"
Vec = tuple[float, float, float]


@dataclass(frozen=True)
class Plan:
    """A validated plan (CT frame, metres)."""

    pins_ct_m: tuple[Vec, ...]
    implant_position_ct_m: Vec
    implant_axis_ct: Vec
    cavity_ct_m: tuple[Vec, ...]
    pin_localisation_noise_m: float = 0.0

    def cavity_centroid(self) -> Vec:
        c = np.mean(np.asarray(self.cavity_ct_m), axis=0)
        return (float(c[0]), float(c[1]), float(c[2]))

    def to_json(self) -> str:
        return json.dumps({
            "format": FORMAT, "pins_ct_m": [list(p) for p in self.pins_ct_m],
            "pin_localisation_noise_m": self.pin_localisation_noise_m,
            "implant": {"position_ct_m": list(self.implant_position_ct_m),
                        "axis_ct": list(self.implant_axis_ct)},
            "cavity_ct_m": [list(p) for p in self.cavity_ct_m]}, indent=2) + "\n"


def _vec(where: str, v: Any) -> Vec:
    if (not isinstance(v, (list, tuple)) or len(v) != 3
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise UsageError(f"{where}: expected [x, y, z] numbers, got {v!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def from_dict(d: Any, source: str = "plan") -> Plan:
    """Validate a parsed plan; UsageError naming the key."""
    if not isinstance(d, dict):
        raise UsageError(f"{source}: a plan is a table/object")
    if d.get("format", FORMAT) != FORMAT:
        raise UsageError(f"{source}: format {d.get('format')!r} is not {FORMAT!r}")
    known = {"format", "pins_ct_m", "pin_localisation_noise_m", "implant", "cavity_ct_m"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise UsageError(f"{source}: unknown key {unknown[0]!r} "
                         f"(known: {', '.join(sorted(known))})")
    pins = d.get("pins_ct_m")
    if not isinstance(pins, list) or len(pins) < 3:
        raise UsageError(f"{source}: pins_ct_m must list three or more [x, y, z]")
    pins_t = tuple(_vec(f"{source}: pins_ct_m[{i}]", p) for i, p in enumerate(pins))
    a = np.asarray(pins_t)
    if np.linalg.svd(a - a.mean(axis=0), compute_uv=False)[1] < 1e-4:
        raise UsageError(f"{source}: pins_ct_m are (nearly) collinear: no registration")
    imp = d.get("implant", {})
    if not isinstance(imp, dict):
        raise UsageError(f"{source}: implant must be a table with position_ct_m and axis_ct")
    pos = _vec(f"{source}: implant.position_ct_m", imp.get("position_ct_m", [0.0, 0.0, -0.03]))
    axis = _vec(f"{source}: implant.axis_ct", imp.get("axis_ct", [0.0, 0.0, 1.0]))
    if np.linalg.norm(axis) < 1e-9:
        raise UsageError(f"{source}: implant.axis_ct must not be zero")
    cav = d.get("cavity_ct_m", [list(pos)])
    if not isinstance(cav, list) or not cav:
        raise UsageError(f"{source}: cavity_ct_m must list one or more [x, y, z]")
    cav_t = tuple(_vec(f"{source}: cavity_ct_m[{i}]", p) for i, p in enumerate(cav))
    noise = d.get("pin_localisation_noise_m", 0.0)
    if not isinstance(noise, (int, float)) or isinstance(noise, bool) or noise < 0:
        raise UsageError(f"{source}: pin_localisation_noise_m must be a number >= 0")
    return Plan(pins_t, pos, axis, cav_t, float(noise))


def load(path: Path) -> Plan:
    """Read a plan file (.json or .toml)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise UsageError(f"{path}: cannot read the plan: {exc}") from None
    try:
        d = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"{path}: not a valid plan file: {exc}") from None
    return from_dict(d, str(path))


def default_cavity_ct() -> tuple[Vec, ...]:
    """A stem-like cavity: points along the bone block's axis, 5 to 50 mm deep."""
    return tuple((0.0, 0.0, -z) for z in (0.005, 0.015, 0.025, 0.035, 0.045))
