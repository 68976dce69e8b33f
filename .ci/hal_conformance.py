"""Read by mypy in CI (.ci/run), never imported: each board model of `emulator/boards`
implements its firmware HAL protocol of `firmware/hal.py` structurally, so a method renamed
or re-typed on either side of the seam fails the type check."""

from emulator.boards.acc import AccBoard
from emulator.boards.pc import PcBoard
from emulator.boards.safety import SafetyBoard
from firmware.hal import AccHal, PcHal, SafetyHal


def acc(board: AccBoard) -> AccHal:
    return board


def safety(board: SafetyBoard) -> SafetyHal:
    return board


def pc(board: PcBoard) -> PcHal:
    return board
