"""Addressing and overriding the one frozen configuration tree.

`--set a.b.c=VALUE` and a scenario file's `[set]` table both go through `apply_overrides`:
the key is walked through the dataclass tree (integers index tuples of dataclasses), the value
is converted to the field's declared type, and a new tree is built with `dataclasses.replace`,
once per changed section, whose `__post_init__` validates it.  Any bad key or value raises
`UsageError` naming the key and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Union, get_args, get_origin, get_type_hints

from harness.errors import UsageError

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def parse_set(items: list[str]) -> dict[str, str]:
    """`["a.b=1", ...]` -> `{"a.b": "1"}`; a missing `=` is a UsageError."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def convert(key: str, value: Any, tp: Any) -> Any:
    """Convert a string (from --set) or a TOML value to the annotated type `tp`."""
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            if len(options) < len(get_args(tp)):
                return None
        errors = []
        for a in options:
            try:
                return convert(key, value, a)
            except UsageError as exc:
                errors.append(str(exc))
        raise UsageError(errors[0] if errors else f"{key}: cannot convert {value!r}")
    if origin is typing.Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise UsageError(f"{key}: {value!r} is not one of {', '.join(map(repr, allowed))}")
        return value
    if origin is tuple:
        args = get_args(tp)
        items: list[Any]
        if isinstance(value, str):
            items = [v for v in value.strip("()[] ").split(",") if v.strip()]
        elif isinstance(value, (list, tuple)):
            items = list(value)
        else:
            raise UsageError(f"{key}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(f"{key}[{i}]", v, args[0]) for i, v in enumerate(items))
        if len(items) != len(args):
            raise UsageError(f"{key}: expected {len(args)} values, got {len(items)}")
        pairs = enumerate(zip(items, args, strict=True))
        return tuple(convert(f"{key}[{i}]", v, a) for i, (v, a) in pairs)
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _TRUE | _FALSE:
            return value.lower() in _TRUE
        raise UsageError(f"{key}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, bool):
            raise UsageError(f"{key}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        text = str(value).strip().replace("_", "")
        try:
            return int(text, 0)  # exact: 1767225600000000123, 0x7FF, 1_000_000
        except ValueError:
            pass
        try:
            f = float(text)  # 1e6, 2.5e5: whole numbers written as floats
        except ValueError:
            raise UsageError(f"{key}: expected an integer, got {value!r}") from None
        if not f.is_integer() or abs(f) >= 2 ** 53:
            raise UsageError(f"{key}: expected an integer, got {value!r}")
        return int(f)
    if tp is float:
        if isinstance(value, bool):
            raise UsageError(f"{key}: expected a number, got {value!r}")
        try:
            out = float(str(value).replace("_", "")) if isinstance(value, str) else float(value)
        except (TypeError, ValueError):
            raise UsageError(f"{key}: expected a number, got {value!r}") from None
        if not math.isfinite(out):
            raise UsageError(f"{key}: {out} is not a value (finite numbers only)")
        return out
    if tp is str:
        if not isinstance(value, str):
            raise UsageError(f"{key}: expected a string, got {value!r}")
        return value
    if dataclasses.is_dataclass(tp):
        raise UsageError(f"{key}: is a section, give one of its keys "
                         f"({', '.join(f.name for f in dataclasses.fields(tp))})")
    raise UsageError(f"{key}: values of type {tp} cannot be set")


def _resolve(node: Any, path: list[str], value: Any, full: str) -> Any:
    """Check that `path` names a leaf below `node` and convert `value` to its type."""
    head, rest = path[0], path[1:]
    if isinstance(node, tuple):
        if not head.isdigit() or int(head) >= len(node):
            raise UsageError(f"{full}: {head!r} is not an index 0..{len(node) - 1}")
        item = node[int(head)]
        if rest:
            return _resolve(item, rest, value, full)
        if dataclasses.is_dataclass(item):
            convert(full, value, type(item))  # raises: is a section
        raise UsageError(f"{full}: {head!r} is below a value, not a section")
    if not dataclasses.is_dataclass(node):
        raise UsageError(f"{full}: {head!r} is below a value, not a section")
    names = [f.name for f in dataclasses.fields(node) if f.init]
    if head not in names:
        where = full[: full.rfind(head)].rstrip(".") or "the configuration"
        raise UsageError(f"{full}: no key {head!r} in {where} (known: {', '.join(names)})")
    current = getattr(node, head)
    if rest:
        return _resolve(current, rest, value, full)
    new = convert(full, value, _hints(type(node))[head])
    # A per-axis or per-channel list keeps its length (5 joints, 6 force channels ...), unless
    # its field says it has none (metadata {"variable_length": True}: a list of poses ...).
    free = next(f for f in dataclasses.fields(node) if f.name == head).metadata.get(
        "variable_length", False)
    if isinstance(current, tuple) and current and isinstance(new, tuple) and not free \
            and len(new) != len(current):
        raise UsageError(f"{full}: expected {len(current)} values, got {len(new)}")
    return new


def _rebuild(node: Any, changes: dict[str, Any], prefix: str) -> Any:
    """`node` with `changes` (name -> new value or nested changes) applied, one
    `dataclasses.replace` per section, so that the section's `__post_init__` sees all of its
    new values together (the order of `--set` options never matters)."""
    def new_value(current: Any, change: Any, key: str) -> Any:
        return _rebuild(current, change, f"{prefix}{key}.") if isinstance(change, dict) else \
            change.value

    if isinstance(node, tuple):
        items = list(node)
        for key, change in changes.items():
            items[int(key)] = new_value(items[int(key)], change, key)
        return tuple(items)
    kwargs = {key: new_value(getattr(node, key), change, key) for key, change in changes.items()}
    try:
        return dataclasses.replace(node, **kwargs)
    except (ValueError, TypeError, KeyError) as exc:
        # Sections name the offending field first ("period_ns: ..."); put their path in front.
        raise UsageError(f"{prefix}{exc}") from None
    except ArithmeticError as exc:  # a check that divides by the new value
        keys = ", ".join(_leaf_keys(changes))
        raise UsageError(f"{keys}: not a usable value ({exc})") from None


def _leaf_keys(changes: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for change in changes.values():
        out += _leaf_keys(change) if isinstance(change, dict) else [change.key]
    return out


def _matches(path: list[str], pattern: list[str]) -> bool:
    """`path` is `pattern` or below it; `*` in the pattern matches one tuple index."""
    return len(path) >= len(pattern) and all(
        p == q or (q == "*" and p.isdigit()) for p, q in zip(path, pattern, strict=False))


@dataclasses.dataclass(frozen=True)
class _Leaf:
    value: Any
    key: str  # as the user wrote it


def apply_overrides(cfg: Any, overrides: dict[str, Any]) -> Any:
    """A new configuration tree with every `dotted.key = value` applied.

    A key listed in the tree's `UNSETTABLE` (key -> reason; see `emulator.config`) is refused
    with that reason."""
    unsettable: dict[str, str] = getattr(type(cfg), "UNSETTABLE", {})
    tree: dict[str, Any] = {}
    for key, value in overrides.items():
        path = [p for p in key.split(".") if p]
        if not path:
            raise UsageError(f"--set {key!r}: empty key")
        for fixed, why in unsettable.items():
            if _matches(path, fixed.split(".")):
                raise UsageError(f"{key}: cannot be set: {why}")
        leaf = _Leaf(_resolve(cfg, path, value, key), key)
        node = tree
        for head in path[:-1]:
            node = node.setdefault(head, {})
        node[path[-1]] = leaf
    return _rebuild(cfg, tree, "") if tree else cfg


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """Every leaf of the tree as `dotted.key -> value` (for summaries and `--help` listings)."""
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(cfg):
        for f in dataclasses.fields(cfg):
            out.update(flatten(getattr(cfg, f.name), f"{prefix}{f.name}."))
    elif isinstance(cfg, tuple) and cfg and dataclasses.is_dataclass(cfg[0]):
        for i, item in enumerate(cfg):
            out.update(flatten(item, f"{prefix}{i}."))
    else:
        out[prefix.rstrip(".")] = list(cfg) if isinstance(cfg, tuple) else cfg
    return out
