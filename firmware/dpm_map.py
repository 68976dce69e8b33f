"""Word map of the dual-port memory between the Safety Processor and the PC (16-bit words).

One definition used by both firmwares and by `docs/dpm.md`.  Forces are fixed-point:
FORCE_SCALE_N newtons and TORQUE_SCALE_NM newton-metres per raw unit, signed 16-bit.
"""

from __future__ import annotations

FORCE_SCALE_N = 0.01  # +-327.67 N
TORQUE_SCALE_NM = 0.001  # +-32.767 N m

# Force block, written by the SP after every A/D conversion, guarded by semaphore SEM_FORCE.
FORCE_SEQ = 0x000  # sequence counter, +1 per block (wraps at 16 bits)
FORCE_T_LO = 0x001  # sample time, SP clock in microseconds, low word
FORCE_T_HI = 0x002  # high word
FORCE_RAW = 0x003  # 6 words: raw A/D counts Fx Fy Fz Mx My Mz (signed)
FORCE_FT = 0x009  # 6 words: scaled Fx Fy Fz (FORCE_SCALE_N) Mx My Mz (TORQUE_SCALE_NM)
FORCE_BLOCK_LEN = 15  # words FORCE_SEQ .. FORCE_FT+5
# Trailing copy of the sequence counter (added by the firmware owner for torn-read detection).
# The SP writes FORCE_SEQ_END first, then the data words, then FORCE_SEQ last; a reader that
# reads FORCE_SEQ .. FORCE_SEQ_END in ascending order got a consistent block iff both match.
FORCE_SEQ_END = 0x00F
FORCE_READ_LEN = 16  # FORCE_SEQ .. FORCE_SEQ_END

# Safety status, written by the SP.
SP_STATUS = 0x010  # bit0 pause, bit1 stop (relay tripped), bit2 relay permit, bit3 power sensed,
#                    bit4 guarded-move threshold reached, bit5 encoder mismatch, bit6 pause check on
SP_STOP_THRESHOLD = 0x011  # the SP's own force stop threshold (FORCE_SCALE_N), read-only to the PC
SP_HEARTBEAT = 0x012  # incremented by the SP every A/D sample (watchdog for the PC)

# Written by the PC.
PC_PAUSE_THRESHOLD = 0x020  # force pause threshold (FORCE_SCALE_N)
PC_GUARD_THRESHOLD = 0x021  # guarded-move threshold (FORCE_SCALE_N), 0 = off
PC_CONTROL = 0x022  # bit0 pause check enable, bit1 clear pause (edge), bit2 guard enable
PC_HEARTBEAT = 0x023  # incremented by the PC every RT tick (watchdog for the SP)

STATUS_PAUSE = 1 << 0
STATUS_STOP = 1 << 1
STATUS_PERMIT = 1 << 2
STATUS_POWER = 1 << 3
STATUS_GUARD = 1 << 4
STATUS_ENC_MISMATCH = 1 << 5
STATUS_PAUSE_CHECK = 1 << 6

CONTROL_PAUSE_CHECK = 1 << 0
CONTROL_CLEAR_PAUSE = 1 << 1
CONTROL_GUARD_ENABLE = 1 << 2

SEM_FORCE = 0  # hardware semaphore guarding the force block
N_SEMAPHORES = 8
DPM_WORDS = 0x400  # 2 KiB


class DpmWord(tuple):
    """(addr, words, name, writer, meaning): one entry of the map, for docs and tools."""

    __slots__ = ()

    def __new__(cls, addr: int, words: int, name: str, writer: str, meaning: str) -> DpmWord:
        return super().__new__(cls, (addr, words, name, writer, meaning))


MAP: tuple[DpmWord, ...] = (
    DpmWord(FORCE_SEQ, 1, "FORCE_SEQ", "SP",
            "force block sequence counter, +1 per block (wraps); written last"),
    DpmWord(FORCE_T_LO, 2, "FORCE_T", "SP", "sample time, SP clock, microseconds (lo, hi)"),
    DpmWord(FORCE_RAW, 6, "FORCE_RAW", "SP", "raw A/D counts Fx Fy Fz Mx My Mz (signed)"),
    DpmWord(FORCE_FT, 6, "FORCE_FT", "SP",
            f"scaled Fx Fy Fz ({FORCE_SCALE_N} N) Mx My Mz ({TORQUE_SCALE_NM} N m), signed"),
    DpmWord(FORCE_SEQ_END, 1, "FORCE_SEQ_END", "SP",
            "copy of the sequence counter, written first: FORCE_SEQ != FORCE_SEQ_END = torn"),
    DpmWord(SP_STATUS, 1, "SP_STATUS", "SP",
            "bit0 pause, bit1 stop (relay tripped), bit2 relay permit, bit3 power sensed, "
            "bit4 guarded-move threshold reached, bit5 encoder mismatch, bit6 pause check on"),
    DpmWord(SP_STOP_THRESHOLD, 1, "SP_STOP_THRESHOLD", "SP",
            f"the SP's own force stop threshold ({FORCE_SCALE_N} N), published; the SP never "
            "reads it back, so the PC cannot change or disable it"),
    DpmWord(SP_HEARTBEAT, 1, "SP_HEARTBEAT", "SP", "+1 every A/D sample (the PC's watchdog)"),
    DpmWord(PC_PAUSE_THRESHOLD, 1, "PC_PAUSE_THRESHOLD", "PC",
            f"force pause threshold ({FORCE_SCALE_N} N)"),
    DpmWord(PC_GUARD_THRESHOLD, 1, "PC_GUARD_THRESHOLD", "PC",
            f"guarded-move threshold ({FORCE_SCALE_N} N), 0 = off"),
    DpmWord(PC_CONTROL, 1, "PC_CONTROL", "PC",
            "bit0 pause check enable, bit1 clear pause (edge), bit2 guard enable"),
    DpmWord(PC_HEARTBEAT, 1, "PC_HEARTBEAT", "PC", "+1 every RT tick (the SP's watchdog)"),
)
