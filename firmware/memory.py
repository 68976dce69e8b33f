"""What the PC remembers between verbs: taught poses and the results of tactile searches.

The PC's RAM/disk as the operator's procedure fills it: the teach button appends a pose, each
tactile verb appends its result, and later verbs (ball-in-cone, registration, calibration)
read them by index.  Plain frozen records; the lists are the only mutable part.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ContactResult:
    """One point of contact (paper 3.1): ball centre at zero force, in the base frame (m)."""

    direction: tuple[float, float, float]  # unit search direction, base frame
    centre_m: tuple[float, float, float]   # ball centre at the zero crossing
    point_m: tuple[float, float, float]    # surface point: centre + probe radius * direction
    points: int                            # readings in the regression
    residual_n: float                      # RMS residual of the force-position fit
    stiffness_n_per_m: float               # slope of the fit (contact stiffness seen)


@dataclass(frozen=True)
class CentreResult:
    """Top centre of a cylinder (paper 3.2), ball-centre coordinates, base frame (m)."""

    centre_m: tuple[float, float, float]
    normal: tuple[float, float, float]
    radius_m: float                        # circle of the ball centres on the edge
    pose: tuple[float, float, float, float, float]  # tool pose (yaw, pitch) of the search


@dataclass(frozen=True)
class PinResult:
    """A ball-in-cone seat (paper 3.3): ball centre seated in the socket, base frame (m)."""

    centre_m: tuple[float, float, float]
    normal: tuple[float, float, float]
    suspect: bool                          # the ball did not settle like a seat
    lateral_n: float                       # residual lateral force when settled


@dataclass
class PcMemory:
    """Lists the verbs append to (and `clear` empties)."""

    taught: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    contacts: list[ContactResult] = field(default_factory=list)
    centres: list[CentreResult] = field(default_factory=list)
    pins: list[PinResult] = field(default_factory=list)
    registration: object | None = None     # registration.Registration of the last fit

    def clear(self) -> None:
        self.taught.clear()
        self.contacts.clear()
        self.centres.clear()
        self.pins.clear()
        self.registration = None
