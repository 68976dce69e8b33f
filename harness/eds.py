"""EDS files (CiA 306) of the nodes' object dictionaries (`firmware.objdict`).

The dictionaries are built exactly as the firmware builds them (from the same firmware
configurations the system configuration derives: `SystemConfig.acc_firmware`, `pc.firmware`,
`sp.firmware`), so the thresholds an EDS shows are the ones the node answers by SDO.
"""

from __future__ import annotations

from emulator.config import ACC_NODES, SystemConfig
from firmware import canmatrix as cm
from firmware import objdict as od
from firmware.objdict import acc_dictionary, pc_dictionary, sp_dictionary

_MANDATORY = (0x1000, 0x1001, 0x1018)
_BAUD_KBIT = (10, 20, 50, 125, 250, 500, 800, 1000)


def node_dictionaries(cfg: SystemConfig | None = None) -> dict[int, od.NodeDictionary]:
    """Every node's dictionary for the configuration ``cfg`` (the defaults if None)."""
    cfg = cfg or SystemConfig()
    out = {node: acc_dictionary(cfg.acc_firmware(i)) for i, node in enumerate(ACC_NODES)}
    out[cm.NODE_SP] = sp_dictionary(cfg.sp.firmware)
    out[cm.NODE_PC] = pc_dictionary(cfg.pc.firmware)
    return dict(sorted(out.items()))


def _value(v: od.OdVar) -> str:
    if isinstance(v.value, str):
        return v.value
    if v.dtype in od.SIGNED_TYPES or v.dtype == od.BOOLEAN:
        return str(v.value)
    return f"0x{v.value:0{2 * (v.size or 4)}X}"


def _var_lines(v: od.OdVar) -> list[str]:
    lines = [f"ParameterName={v.name}", "ObjectType=0x7", f"DataType=0x{v.dtype:04X}",
             f"AccessType={v.access}", f"DefaultValue={_value(v)}",
             f"PDOMapping={int(v.pdo_mappable)}"]
    if v.comment:
        lines.insert(1, f";{v.comment}")
    return lines


def eds_text(d: od.NodeDictionary, bitrate: int = 1_000_000) -> str:
    """The EDS of dictionary ``d`` (``bitrate``: the bus's, marked in [DeviceInfo])."""
    name = od.DEVICE_NAME[d.node_id]
    n_tx = sum(p.transmit for p in d.pdos)
    identity = {v.sub: v.value for o in d.objects if o.index == 0x1018 for v in o.subs}
    out = [
        "[FileInfo]", f"FileName={d.name.lower()}.eds", "FileVersion=1", "FileRevision=0",
        "EDSVersion=4.0", f"Description={name}, node {d.node_id}",
        "CreationTime=12:00AM", "CreationDate=01-01-2026", "CreatedBy=robodoc-emu eds", "",
        "[DeviceInfo]", "VendorName=robodoc-emulator", f"VendorNumber=0x{identity[1]:08X}",
        f"ProductName={name}", f"ProductNumber=0x{identity[2]:08X}",
        f"RevisionNumber=0x{identity[3]:08X}", f"OrderCode={d.name}",
    ]
    out += [f"BaudRate_{k}={int(k * 1000 <= 1_000_000)}" for k in _BAUD_KBIT]
    out += [f"SimpleBootUpMaster={int(d.node_id == cm.NODE_PC)}",
            f"SimpleBootUpSlave={int(d.node_id != cm.NODE_PC)}",
            "Granularity=0", "DynamicChannelsSupported=0", "GroupMessaging=0",
            f"NrOfRXPDO={len(d.pdos) - n_tx}", f"NrOfTXPDO={n_tx}", "LSS_Supported=0", "",
            "[DummyUsage]"]
    out += [f"Dummy{i:04X}=1" for i in range(1, 8)]
    out += ["", "[Comments]", "Lines=1", f"Line1=bus bitrate {bitrate} bit/s", ""]
    groups = {"MandatoryObjects": [o for o in d.objects if o.index in _MANDATORY],
              "OptionalObjects": [o for o in d.objects
                                  if o.index not in _MANDATORY and o.index < 0x2000],
              "ManufacturerObjects": [o for o in d.objects if 0x2000 <= o.index < 0x6000]}
    for group, objs in groups.items():
        out += [f"[{group}]", f"SupportedObjects={len(objs)}"]
        out += [f"{i}=0x{o.index:04X}" for i, o in enumerate(objs, start=1)]
        out.append("")
        for o in objs:
            if o.code == od.VAR:
                out += [f"[{o.index:04X}]", *_var_lines(o.subs[0]), ""]
                continue
            out += [f"[{o.index:04X}]", f"ParameterName={o.name}", f"ObjectType=0x{o.code:X}",
                    f"SubNumber={len(o.subs)}", ""]
            for v in o.subs:
                out += [f"[{o.index:04X}sub{v.sub:X}]", *_var_lines(v), ""]
    return "\r\n".join(out)  # CiA 306 files are DOS text
