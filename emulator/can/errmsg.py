"""SocketCAN error messages of the virtual bus: what a listener sees of errors and states.

The bus (`emulator.can.bus`) decides when an error frame ends and when a controller changes
state; these functions turn those moments into the SocketCAN error-frame payloads of
``linux/can/error.h`` (class mask as the id, 8 data bytes, the counters in bytes 6 and 7), as
`SimMessage`s stamped with the absolute instant.
"""

from __future__ import annotations

from .controller import PASSIVE_LIMIT, WARNING_LIMIT, CanController
from .frame import Frame, field_at
from .message import SimMessage, error_message
from .socketcan import (
    CAN_ERR_ACK,
    CAN_ERR_BUSERROR,
    CAN_ERR_BUSOFF,
    CAN_ERR_CNT,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_RX_PASSIVE,
    CAN_ERR_CRTL_RX_WARNING,
    CAN_ERR_CRTL_TX_PASSIVE,
    CAN_ERR_CRTL_TX_WARNING,
    CAN_ERR_PROT,
    CAN_ERR_PROT_ACTIVE,
    CAN_ERR_PROT_LOC,
    CAN_ERR_PROT_TX,
    CAN_ERR_RESTARTED,
    PROT_TYPE_OF_KIND,
)
from .verdicts import BitError


def _counters(data: bytearray, c: CanController) -> bytearray:
    data[6] = min(c.tec, 255)
    data[7] = min(c.rec, 255)
    return data


def error_frame_message(tx: CanController, frame: Frame, err: BitError, ack_error: bool,
                        dominant: bool, k: int, abs_ns: int, channel: str) -> SimMessage:
    """The error frame that destroyed ``frame`` at bit ``k``, with the transmitter's counters
    after this error."""
    data = bytearray(8)
    if ack_error or err.kind == "ack":
        # data[2..3] are only valid with the PROT class bit (error.h), so it goes with
        # the ACK location; the transmitter is the one that misses the ACK.
        cls = CAN_ERR_ACK | CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT
        data[2] = CAN_ERR_PROT_TX
        data[3] = CAN_ERR_PROT_LOC["ACK"]
    else:
        cls = CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT
        data[2] = PROT_TYPE_OF_KIND.get(err.kind, 0)
        if err.detector in ("tx", tx.name):
            data[2] |= CAN_ERR_PROT_TX
        if dominant:
            data[2] |= CAN_ERR_PROT_ACTIVE
        data[3] = CAN_ERR_PROT_LOC[field_at(frame, k)]
    return error_message(cls, _counters(data, tx), abs_ns, channel)


def level_message(c: CanController, level: int, abs_ns: int, channel: str) -> SimMessage:
    """``c`` crossed a SocketCAN level: 0 active, 1 warning, 2 passive."""
    data = bytearray(8)
    if level == 2:
        data[1] = ((CAN_ERR_CRTL_TX_PASSIVE if c.tec >= PASSIVE_LIMIT else 0)
                   | (CAN_ERR_CRTL_RX_PASSIVE if c.rec >= PASSIVE_LIMIT else 0))
    elif level == 1:
        data[1] = ((CAN_ERR_CRTL_TX_WARNING if c.tec >= WARNING_LIMIT else 0)
                   | (CAN_ERR_CRTL_RX_WARNING if c.rec >= WARNING_LIMIT else 0))
    else:
        data[1] = CAN_ERR_CRTL_ACTIVE
    return error_message(CAN_ERR_CRTL | CAN_ERR_CNT, _counters(data, c), abs_ns, channel)


def bus_off_message(c: CanController, abs_ns: int, channel: str) -> SimMessage:
    """``c`` went bus-off (TEC > 255)."""
    return error_message(CAN_ERR_BUSOFF | CAN_ERR_CNT, _counters(bytearray(8), c), abs_ns,
                         channel)


def restarted_message(abs_ns: int, channel: str) -> SimMessage:
    """A bus-off controller recovered (128 x 11 recessive bits)."""
    return error_message(CAN_ERR_RESTARTED, bytes(8), abs_ns, channel)
