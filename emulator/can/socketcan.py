"""SocketCAN error-frame vocabulary (values from ``linux/can/error.h``).

Error frames handed to trace listeners use these classes as ``arbitration_id`` and the
documented ``data[0..7]`` layout, so tools that know SocketCAN decode them as a Linux capture.
"""

from __future__ import annotations

CAN_ERR_DLC = 8

# error class (mask) in can_id
CAN_ERR_TX_TIMEOUT = 0x00000001
CAN_ERR_LOSTARB = 0x00000002
CAN_ERR_CRTL = 0x00000004
CAN_ERR_PROT = 0x00000008
CAN_ERR_TRX = 0x00000010
CAN_ERR_ACK = 0x00000020
CAN_ERR_BUSOFF = 0x00000040
CAN_ERR_BUSERROR = 0x00000080
CAN_ERR_RESTARTED = 0x00000100
CAN_ERR_CNT = 0x00000200  # data[6] = TEC, data[7] = REC are valid

# data[1]: controller problems
CAN_ERR_CRTL_UNSPEC = 0x00
CAN_ERR_CRTL_RX_OVERFLOW = 0x01
CAN_ERR_CRTL_TX_OVERFLOW = 0x02
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_CRTL_ACTIVE = 0x40

# data[2]: protocol error type
CAN_ERR_PROT_UNSPEC = 0x00
CAN_ERR_PROT_BIT = 0x01
CAN_ERR_PROT_FORM = 0x02
CAN_ERR_PROT_STUFF = 0x04
CAN_ERR_PROT_BIT0 = 0x08
CAN_ERR_PROT_BIT1 = 0x10
CAN_ERR_PROT_OVERLOAD = 0x20
CAN_ERR_PROT_ACTIVE = 0x40
CAN_ERR_PROT_TX = 0x80

# data[3]: protocol error location
CAN_ERR_PROT_LOC: dict[str, int] = {
    "UNSPEC": 0x00,
    "SOF": 0x03,
    "ID28_21": 0x02,
    "ID20_18": 0x06,
    "SRTR": 0x04,
    "IDE": 0x05,
    "ID17_13": 0x07,
    "ID12_05": 0x0F,
    "ID04_00": 0x0E,
    "RTR": 0x0C,
    "RES1": 0x0D,
    "RES0": 0x09,
    "DLC": 0x0B,
    "DATA": 0x0A,
    "CRC_SEQ": 0x08,
    "CRC_DEL": 0x18,
    "ACK": 0x19,
    "ACK_DEL": 0x1B,
    "EOF": 0x1A,
    "INTERM": 0x12,
}

# Error kinds a wire hook may name -> data[2] type bits.
PROT_TYPE_OF_KIND: dict[str, int] = {
    "bit": CAN_ERR_PROT_BIT,
    "bit0": CAN_ERR_PROT_BIT | CAN_ERR_PROT_BIT0,
    "bit1": CAN_ERR_PROT_BIT | CAN_ERR_PROT_BIT1,
    "stuff": CAN_ERR_PROT_STUFF,
    "form": CAN_ERR_PROT_FORM,
    "crc": CAN_ERR_PROT_UNSPEC,  # error.h has no CRC type bit; the location says CRC_SEQ
    "ack": CAN_ERR_PROT_UNSPEC,
}
