"""Typed options: a dataclass filled from a config mapping, so that a typo is an error.

:func:`from_mapping` checks every key of a config node against the dataclass's fields (an
unknown key raises :class:`~ross.errors.RossConfigError` naming ``<where>.<key>`` and the closest
valid key) and every value against the field's annotation: ``str``, ``int``, ``float`` (an int
is a float), ``bool``, ``None``, classes such as ``Path``, ``Literal[...]``, unions, ``list[...]``
/ ``dict[...]`` (containers only, not their items) and nested dataclasses (filled from a mapping
the same way). Values are kept as given; the node itself is never modified.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, Literal, TypeVar, Union

from ross.errors import RossConfigError

T = TypeVar("T")


def from_mapping(cls: type[T], node: Mapping[str, Any] | None, where: str, *, ignore: Iterable[str] = ()) -> T:
    """An instance of the dataclass ``cls`` from the config ``node`` at ``where`` (e.g. ``source``).

    Keys in ``ignore`` are valid at ``where`` but read by someone else: they are skipped (and
    offered as suggestions). Raises :class:`RossConfigError` for an unknown key or a wrong type.
    """
    node = {} if node is None else node
    if not isinstance(node, Mapping):
        raise RossConfigError(f"{where}={node!r}: expected a mapping of options")
    ignore = set(ignore)
    hints = typing.get_type_hints(cls)
    fields = [f.name for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]
    values: dict[str, Any] = {}
    for key, value in node.items():
        key = str(key)
        if key in ignore:
            continue
        if key not in fields:
            raise RossConfigError(_unknown(key, fields + sorted(ignore), where))
        values[key] = _checked(value, hints[key], f"{where}.{key}" if where else key)
    return cls(**values)


def _unknown(key: str, valid: list[str], where: str) -> str:
    close = difflib.get_close_matches(key, valid, n=1)
    prefix = f"{where}." if where else ""
    hint = f"; did you mean {prefix}{close[0]}?" if close else ""
    have = ", ".join(valid) or "none"
    return f"{prefix}{key}: unknown option{hint} (valid: {have})"


def _checked(value: Any, tp: Any, where: str) -> Any:
    """``value`` if it matches the annotation ``tp`` (a nested dataclass is built), else an error."""
    ok, out = _match(value, tp, where)
    if not ok:
        raise RossConfigError(f"{where}={value!r}: expected {_describe(tp)}")
    return out


def _match(value: Any, tp: Any, where: str) -> tuple[bool, Any]:
    origin = typing.get_origin(tp)
    if tp is Any:
        return True, value
    if origin is Union or origin is types.UnionType:
        for arg in typing.get_args(tp):
            ok, out = _match(value, arg, where)
            if ok:
                return True, out
        return False, value
    if origin is Literal:
        return value in typing.get_args(tp), value
    if tp is None or tp is type(None):
        return value is None, value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return True, value
        if isinstance(value, Mapping):
            return True, from_mapping(tp, value, where)
        return False, value
    if origin is not None:  # list[...], dict[...], tuple[...]: the container only
        base = {list: (list, tuple), tuple: (list, tuple), dict: Mapping}.get(origin, origin)
        return isinstance(value, base) and not isinstance(value, str), value
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool), value
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    return isinstance(value, tp), value


def _describe(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Union or origin is types.UnionType:
        return " or ".join(_describe(a) for a in typing.get_args(tp))
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if tp is None or tp is type(None):
        return "null"
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({', '.join(f.name for f in dataclasses.fields(tp))})"
    return getattr(tp, "__name__", str(tp))


def check_keys(node: Mapping[str, Any], reference: Mapping[str, Any], where: str, *,
               open_nodes: Iterable[str] = ()) -> None:
    """Raise :class:`RossConfigError` for the first key of ``node`` that ``reference`` (a complete,
    valid config of the same shape) does not have, naming ``<where>.<key>`` and the closest valid
    key. Mappings present in both are checked recursively, except the keys in ``open_nodes``
    (dotted paths below ``where`` whose content someone else checks, e.g. an instantiate node) and
    nodes whose reference value is not a mapping (null, a value a mapping may replace)."""
    opened = set(open_nodes)
    for key, value in node.items():
        key = str(key)
        if key not in reference:
            raise RossConfigError(_unknown(key, [str(k) for k in reference], where))
        sub = reference[key]
        if key in opened or not isinstance(value, Mapping) or not isinstance(sub, Mapping):
            continue
        inner = {o[len(key) + 1:] for o in opened if o.startswith(f"{key}.")}
        check_keys(value, sub, f"{where}.{key}" if where else key, open_nodes=inner)
