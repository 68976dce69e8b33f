"""The CANopen object dictionary of every node, defined once beside the CAN matrix.

Each node's SDO server (`firmware.sdo`) serves the dictionary built here and
`harness.eds` exports the same definition as an EDS file, so a CANopen tool sees exactly what
the firmware answers.  The PDO objects are derived from `firmware.canmatrix`: every PDO a node
sends is a TPDO (0x1800+k communication, 0x1A00+k mapping), every PDO it consumes an RPDO
(0x1400+k, 0x1600+k), numbered k = 0, 1, ... in CAN id order.  Each PDO's signals are the
sub-indices of one record in the manufacturer area (TPDO k: 0x2000+k, RPDO k: 0x2100+k), which
holds the values of the last such PDO sent or received (0 before the first); the mapping
entries point there, with dummy entries (CiA 301 0x0001..0x0007) for the unused bits.
Record 0x2200 holds a node's read-only parameters (thresholds) from its firmware's
configuration: `acc_dictionary`, `sp_dictionary`, `pc_dictionary` build each node's
dictionary the one way the firmware and the EDS export both use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from firmware import canmatrix as cm
from firmware import dpm_map as dm

if TYPE_CHECKING:  # configuration types only: the firmware modules import this one
    from firmware.acc import AccConfig
    from firmware.pc import PcConfig
    from firmware.safety import SafetyConfig

# CiA 301 data types (object dictionary indices 0x0001..0x0009).
BOOLEAN = 0x0001
INTEGER8 = 0x0002
INTEGER16 = 0x0003
INTEGER32 = 0x0004
UNSIGNED8 = 0x0005
UNSIGNED16 = 0x0006
UNSIGNED32 = 0x0007
VISIBLE_STRING = 0x0009

TYPE_BITS = {BOOLEAN: 1, INTEGER8: 8, INTEGER16: 16, INTEGER32: 32, UNSIGNED8: 8,
             UNSIGNED16: 16, UNSIGNED32: 32}
SIGNED_TYPES = frozenset((INTEGER8, INTEGER16, INTEGER32))

# Object codes (CiA 306).
VAR, ARRAY, RECORD = 0x7, 0x8, 0x9

TPDO_IMAGE_BASE = 0x2000
RPDO_IMAGE_BASE = 0x2100
PARAMETERS = 0x2200
ERROR_FIELD_SIZE = 8  # sub-indices of 0x1003
RTR_NOT_ALLOWED = 0x4000_0000  # COB-ID bit 30 of a TPDO
SYNC_PRODUCER = 0x4000_0000  # COB-ID SYNC bit 30: this node generates SYNC

VENDOR_ID = 0x0000_1992  # placeholder: the emulated boards have no CiA vendor id
PRODUCT_CODE = {cm.NODE_ACC1: 0x0001, cm.NODE_ACC2: 0x0001, cm.NODE_ACC3: 0x0001,
                cm.NODE_SP: 0x0002, cm.NODE_PC: 0x0003}
REVISION = 0x0001_0000
DEVICE_NAME = {cm.NODE_ACC1: "ROBODOC Axis Control Card 1 (theta1, theta2)",
               cm.NODE_ACC2: "ROBODOC Axis Control Card 2 (z, roll)",
               cm.NODE_ACC3: "ROBODOC Axis Control Card 3 (pitch, spindle)",
               cm.NODE_SP: "ROBODOC Safety Processor",
               cm.NODE_PC: "ROBODOC Industrial PC (NMT master, SYNC producer)"}
SOFTWARE_VERSION = "robodoc-emulator 0.1"

# Transmission types (CiA 301): synchronous on every SYNC, or event-driven.
TT_SYNC = 1
TT_EVENT = 0xFE


@dataclass(frozen=True)
class OdVar:
    """One sub-index.  ``access`` is "ro", "rw" or "const"; ``value`` the initial value."""

    index: int
    sub: int
    name: str
    dtype: int
    access: str = "ro"
    value: int | str = 0
    pdo_mappable: bool = False
    comment: str = ""

    @property
    def size(self) -> int | None:
        """Bytes on SDO (None for a string: its length)."""
        bits = TYPE_BITS.get(self.dtype)
        return None if bits is None else max(1, bits // 8)


@dataclass(frozen=True)
class OdObject:
    """One index: a VAR (one sub-index 0) or an ARRAY / RECORD (sub 0 = highest sub-index)."""

    index: int
    name: str
    code: int
    subs: tuple[OdVar, ...]


@dataclass(frozen=True)
class Parameter:
    """A read-only application parameter of record 0x2200 (raw integer, unit in the name)."""

    name: str
    dtype: int
    value: int
    comment: str = ""


@dataclass(frozen=True)
class PdoDef:
    """A PDO as the dictionary describes it: its matrix message and its image record."""

    message: cm.MessageDef
    comm_index: int
    map_index: int
    image_index: int
    transmit: bool


@dataclass(frozen=True)
class NodeDictionary:
    """Everything a node's object dictionary holds."""

    node_id: int
    name: str
    objects: tuple[OdObject, ...]
    pdos: tuple[PdoDef, ...]

    def var(self, index: int, sub: int) -> OdVar | None:
        """The entry at index:sub, or None."""
        return self._vars.get((index, sub))

    def has_index(self, index: int) -> bool:
        return index in self._indices

    def __post_init__(self) -> None:
        object.__setattr__(self, "_vars", {(v.index, v.sub): v for o in self.objects
                                           for v in o.subs})
        object.__setattr__(self, "_indices", {o.index for o in self.objects})


def signal_type(sig: cm.Signal) -> int:
    """The CiA 301 type that carries a matrix signal (lengths 1, 8, 16, 32)."""
    if sig.length == 1:
        return BOOLEAN
    table = {8: (UNSIGNED8, INTEGER8), 16: (UNSIGNED16, INTEGER16), 32: (UNSIGNED32, INTEGER32)}
    if sig.length not in table:
        raise ValueError(f"signal {sig.name}: {sig.length} bits has no CiA 301 type")
    return table[sig.length][sig.signed]


def _dummy_entries(start: int, end: int) -> list[int]:
    """Mapping entries for unused bits start..end-1 (dummies by alignment, widest first)."""
    out = []
    bit = start
    while bit < end:
        for dtype, width in ((UNSIGNED32, 32), (UNSIGNED16, 16), (UNSIGNED8, 8), (BOOLEAN, 1)):
            if bit % width == 0 and bit + width <= end:
                out.append((dtype << 16) | width)
                bit += width
                break
    return out


def mapping_entries(msg: cm.MessageDef, image_index: int) -> list[int]:
    """The 0x1600/0x1A00 sub-index values (index << 16 | sub << 8 | bits) of a message."""
    out: list[int] = []
    bit = 0
    for i, s in enumerate(sorted(msg.signals, key=lambda s: s.start), start=1):
        out += _dummy_entries(bit, s.start)
        out.append((image_index << 16) | (i << 8) | s.length)
        bit = s.start + s.length
    return out + _dummy_entries(bit, 8 * msg.length)


def _is_pdo(msg: cm.MessageDef) -> bool:
    return 0x180 < msg.frame_id < 0x580


def node_pdos(node_id: int) -> tuple[PdoDef, ...]:
    """The node's TPDOs and RPDOs from the CAN matrix, in CAN id order."""
    name = cm.NODE_NAMES[node_id]
    tx = [m for m in cm.MESSAGES if _is_pdo(m) and m.sender == name]
    rx = [m for m in cm.MESSAGES if _is_pdo(m) and name in m.receivers]
    return tuple([PdoDef(m, 0x1800 + k, 0x1A00 + k, TPDO_IMAGE_BASE + k, True)
                  for k, m in enumerate(tx)]
                 + [PdoDef(m, 0x1400 + k, 0x1600 + k, RPDO_IMAGE_BASE + k, False)
                    for k, m in enumerate(rx)])


def _var(index: int, name: str, dtype: int, access: str, value: int | str,
         comment: str = "") -> OdObject:
    return OdObject(index, name, VAR, (OdVar(index, 0, name, dtype, access, value,
                                             comment=comment),))


def _compound(index: int, name: str, code: int, subs: list[tuple[str, int, str, int | str]],
              sub0_access: str = "const") -> OdObject:
    entries = [OdVar(index, 0, "Highest sub-index supported", UNSIGNED8, sub0_access,
                     len(subs))]
    entries += [OdVar(index, i, n, t, a, v) for i, (n, t, a, v) in enumerate(subs, start=1)]
    return OdObject(index, name, code, tuple(entries))


def _pdo_objects(p: PdoDef, sync_node: bool) -> list[OdObject]:
    msg = p.message
    kind = "TPDO" if p.transmit else "RPDO"
    number = (p.comm_index & 0xFF) + 1
    cob = msg.frame_id | (RTR_NOT_ALLOWED if p.transmit else 0)
    tt = TT_SYNC if p.transmit and msg.cycle_time_ms and not sync_node else TT_EVENT
    comm = _compound(p.comm_index, f"{kind}{number} communication parameter ({msg.name})",
                     RECORD, [("COB-ID", UNSIGNED32, "ro", cob),
                              ("Transmission type", UNSIGNED8, "ro", tt)])
    entries = mapping_entries(msg, p.image_index)
    mapping = _compound(p.map_index, f"{kind}{number} mapping parameter ({msg.name})", RECORD,
                        [(f"Mapped object {i}", UNSIGNED32, "ro", e)
                         for i, e in enumerate(entries, start=1)])
    image = OdObject(p.image_index, msg.name, RECORD, (
        OdVar(p.image_index, 0, "Highest sub-index supported", UNSIGNED8, "const",
              len(msg.signals)),
        *(OdVar(p.image_index, i, s.name, signal_type(s), "ro", 0, pdo_mappable=True,
                comment=(f"{s.comment} [{s.scale:g} {s.unit}/bit]" if s.unit else s.comment))
          for i, s in enumerate(sorted(msg.signals, key=lambda s: s.start), start=1))))
    return [comm, mapping, image]


def node_dictionary(node_id: int, parameters: tuple[Parameter, ...] = (),
                    heartbeat_ms: int = 100,
                    consumer_heartbeat: tuple[tuple[int, int], ...] = (),
                    sync_period_us: int = 0) -> NodeDictionary:
    """The dictionary of node ``node_id``.

    ``parameters`` fill record 0x2200; ``consumer_heartbeat`` ((node, ms), ...) and
    ``sync_period_us`` (0x1006, with 0x1005 marking the node as SYNC producer) are the NMT
    master's.
    """
    sync_node = sync_period_us > 0
    objs: list[OdObject] = [
        _var(0x1000, "Device type", UNSIGNED32, "const", 0,
             "no CiA device profile (manufacturer-specific objects)"),
        _var(0x1001, "Error register", UNSIGNED8, "ro", 0),
        OdObject(0x1003, "Pre-defined error field", ARRAY, (
            OdVar(0x1003, 0, "Number of errors", UNSIGNED8, "rw", 0,
                  comment="write 0 to clear the history"),
            *(OdVar(0x1003, i, f"Standard error field {i}", UNSIGNED32, "ro", 0)
              for i in range(1, ERROR_FIELD_SIZE + 1)))),
        _var(0x1005, "COB-ID SYNC", UNSIGNED32, "ro",
             cm.SYNC_ID | (SYNC_PRODUCER if sync_node else 0)),
    ]
    if sync_node:
        objs.append(_var(0x1006, "Communication cycle period", UNSIGNED32, "ro",
                         sync_period_us, "SYNC period in microseconds"))
    objs += [
        _var(0x1008, "Manufacturer device name", VISIBLE_STRING, "const",
             DEVICE_NAME[node_id]),
        _var(0x100A, "Manufacturer software version", VISIBLE_STRING, "const",
             SOFTWARE_VERSION),
        _var(0x1014, "COB-ID EMCY", UNSIGNED32, "ro", cm.EMCY_BASE + node_id),
    ]
    if consumer_heartbeat:
        objs.append(_compound(0x1016, "Consumer heartbeat time", ARRAY,
                              [(f"Consumer heartbeat time {i}", UNSIGNED32, "ro",
                                (n << 16) | ms)
                               for i, (n, ms) in enumerate(consumer_heartbeat, start=1)]))
    objs += [
        _var(0x1017, "Producer heartbeat time", UNSIGNED16, "rw", heartbeat_ms,
             "milliseconds, 0 = off"),
        _compound(0x1018, "Identity object", RECORD, [
            ("Vendor-ID", UNSIGNED32, "ro", VENDOR_ID),
            ("Product code", UNSIGNED32, "ro", PRODUCT_CODE[node_id]),
            ("Revision number", UNSIGNED32, "ro", REVISION),
            ("Serial number", UNSIGNED32, "ro", node_id)]),
        _compound(0x1200, "SDO server parameter", RECORD, [
            ("COB-ID client to server", UNSIGNED32, "ro", 0x600 + node_id),
            ("COB-ID server to client", UNSIGNED32, "ro", 0x580 + node_id)]),
    ]
    pdos = node_pdos(node_id)
    for p in pdos:
        objs += _pdo_objects(p, sync_node)
    if parameters:
        objs.append(OdObject(PARAMETERS, "Parameters", RECORD, (
            OdVar(PARAMETERS, 0, "Highest sub-index supported", UNSIGNED8, "const",
                  len(parameters)),
            *(OdVar(PARAMETERS, i, p.name, p.dtype, "ro", p.value, comment=p.comment)
              for i, p in enumerate(parameters, start=1)))))
    objs.sort(key=lambda o: o.index)
    return NodeDictionary(node_id, cm.NODE_NAMES[node_id], tuple(objs), pdos)


# -- the nodes' dictionaries from their firmware configuration ------------------------------
def acc_dictionary(cfg: AccConfig) -> NodeDictionary:
    """An ACC's dictionary; 0x2200 holds each position channel's following-error limit in the
    bus units of its ACCn_STATUS ferr signal."""
    name = cm.NODE_NAMES[cfg.node_id]
    ferr = {s.name: s for s in cm.message(f"{name}_STATUS").signals}
    params = []
    for c in cfg.channels:
        if c.kind == "rpm":
            continue
        sig = ferr[f"{c.name}_ferr"]
        params.append(Parameter(f"{c.name}_ferr_limit", UNSIGNED32,
                                round(c.ferr_limit / sig.scale),
                                f"following-error limit [{sig.scale:g} {sig.unit}/bit]"))
    return node_dictionary(cfg.node_id, tuple(params),
                           heartbeat_ms=cfg.heartbeat_period_ns // 1_000_000)


def sp_dictionary(cfg: SafetyConfig) -> NodeDictionary:
    """The SP's dictionary; 0x2200 holds its force thresholds, read-only: the stop threshold
    is the SP's own configuration and no tool may write it."""
    scale = dm.FORCE_SCALE_N
    return node_dictionary(cfg.node_id, (
        Parameter("stop_threshold", UNSIGNED16, round(cfg.stop_threshold_n / scale),
                  f"force stop threshold [{scale:g} N/bit]"),
        Parameter("pause_threshold_default", UNSIGNED16,
                  round(cfg.pause_threshold_default_n / scale),
                  f"pause threshold until the PC writes one [{scale:g} N/bit]"),
    ), heartbeat_ms=cfg.heartbeat_period_ns // 1_000_000)


def pc_dictionary(cfg: PcConfig) -> NodeDictionary:
    """The PC's dictionary: SYNC producer (0x1005/0x1006), heartbeat consumer (0x1016), the
    default pause threshold (0x2200)."""
    hb_ms = cfg.consumer_timeout_ns // 1_000_000
    return node_dictionary(
        cfg.node_id,
        (Parameter("pause_threshold_default", UNSIGNED16,
                   round(cfg.pause_threshold_n / dm.FORCE_SCALE_N),
                   f"force pause threshold [{dm.FORCE_SCALE_N:g} N/bit]"),),
        heartbeat_ms=cfg.heartbeat_period_ns // 1_000_000,
        consumer_heartbeat=tuple((n, hb_ms) for n in (*cfg.acc_nodes, cfg.sp_node)),
        sync_period_us=cfg.period_ns // 1000)
