"""Recording sources: one module per raw format in this package, one registry here.

A source module defines a :class:`~ross.datasets.sources.base.Source` subclass (and its
:class:`~ross.datasets.sources.base.Recording`) with a typed ``Options`` dataclass, and registers
it with ``@register_source("<kind>")``; its config is ``conf/labels/source/<kind>.yaml``
(``kind: <kind>``, ``extrinsics``, then one key per ``Options`` field). Every module of this
package is imported when the registry is first asked (:func:`available_sources`,
:func:`make_source`), so adding a source touches those two files only. ``ross labels --help``
lists the registered kinds; ``tests/test_source_contract.py`` runs every one of them.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import pkgutil
from pathlib import Path
from typing import Any, Callable

from ross.datasets.sources.base import COMMON_KEYS, Recording, Source
from ross.errors import RossConfigError

_REGISTRY: dict[str, type[Source]] = {}
_discovered = False


def register_source(kind: str) -> Callable[[type[Source]], type[Source]]:
    """Class decorator: register a :class:`Source` subclass as ``source.kind=<kind>``."""

    def register(cls: type[Source]) -> type[Source]:
        if not (isinstance(cls, type) and issubclass(cls, Source)):
            raise TypeError(f"register_source({kind!r}): {cls!r} is not a Source subclass")
        if not dataclasses.is_dataclass(cls.Options):
            raise TypeError(f"register_source({kind!r}): {cls.__name__}.Options must be a dataclass")
        clash = {f.name for f in dataclasses.fields(cls.Options)} & set(COMMON_KEYS)
        if clash:
            raise TypeError(f"register_source({kind!r}): options {sorted(clash)} are keys every source has")
        other = _REGISTRY.get(kind)
        if other is not None and other.__qualname__ != cls.__qualname__:
            raise TypeError(f"register_source({kind!r}): already registered by {other.__module__}.{other.__name__}")
        cls.kind = kind
        _REGISTRY[kind] = cls
        return cls

    return register


def _discover() -> None:
    global _discovered
    if not _discovered:
        for module in pkgutil.iter_modules(__path__):
            importlib.import_module(f"{__name__}.{module.name}")
        _discovered = True


def available_sources() -> list[str]:
    """The registered source kinds, sorted."""
    _discover()
    return sorted(_REGISTRY)


def source_class(kind: str) -> type[Source]:
    """The :class:`Source` subclass registered as ``kind``."""
    _discover()
    if kind not in _REGISTRY:
        close = difflib.get_close_matches(str(kind), list(_REGISTRY), n=1)
        hint = f"; did you mean source.kind={close[0]}?" if close else ""
        raise RossConfigError(f"source.kind={kind!r}: no such source{hint} (registered: {', '.join(available_sources())})")
    return _REGISTRY[kind]


def make_source(kind: str, raw_dir: str | Path, **options: Any) -> Source:
    """The source of ``kind`` over ``raw_dir``; ``options``: the rest of the ``source`` config node
    (checked against the source's ``Options``; ``extrinsics`` is label generation's and skipped)."""
    return source_class(kind)(raw_dir, **options)


__all__ = ["Recording", "Source", "available_sources", "make_source", "register_source", "source_class"]
