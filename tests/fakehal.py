"""The part of every board's HAL that firmware unit tests fake the same way."""

from __future__ import annotations

from typing import Any


class FakeBoardHal:
    """`firmware.hal.BoardHal` for unit tests: a clock the test sets (`t`, ns) and lists of
    what the firmware sent and reported.  `sent` holds `(can_id, data)`, or
    `(t, can_id, data)` when `timestamp_sends` is set."""

    timestamp_sends = False

    def __init__(self) -> None:
        self.t = 0
        self.sent: list[tuple[Any, ...]] = []
        self.reports: list[tuple[str, dict]] = []
        self.probes: dict[str, float] = {}
        self.accepted: frozenset[int] | None = None  # the acceptance filter last programmed

    def now_ns(self) -> int:
        return self.t

    def can_send(self, can_id: int, data: bytes) -> bool:
        frame = (can_id, bytes(data))
        self.sent.append((self.t, *frame) if self.timestamp_sends else frame)
        return True

    def can_accept(self, can_ids: frozenset[int]) -> None:
        self.accepted = frozenset(can_ids)

    def report(self, kind: str, **details: Any) -> None:
        self.reports.append((kind, details))

    def probe(self, name: str, value: float) -> None:
        self.probes[name] = value
