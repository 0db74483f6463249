"""Crash-safe file writing (everything lands under a temporary name and is renamed into place) and frozen
configs as JSON (``to_json`` / ``from_json``: what config.json holds)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import tempfile
import types
import typing
from typing import Any, Iterator


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """Yields a temporary path beside ``path``; on success it replaces ``path`` in one rename."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", dir=directory)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text(path: str, text: str) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)


def write_json(path: str, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def to_json(value: Any) -> Any:
    """A frozen config (dataclasses, tuples, numbers, strings, None; an object with a ``to_json`` method writes
    itself) as JSON values: ``from_json``'s inverse."""
    if hasattr(value, "to_json"):
        return value.to_json()
    if dataclasses.is_dataclass(value):
        return {f.name: to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [to_json(x) for x in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"{type(value).__name__} is not a config value (a dataclass, tuple, number, string or None)")


def from_json(kind: Any, value: Any) -> Any:
    """``value`` (JSON, as ``to_json`` wrote it) rebuilt as the type ``kind``: dataclasses field by field from
    their annotations, tuples from lists, a class with a ``from_json`` classmethod by it; so that a config read
    back equals the one written."""
    origin, parts = typing.get_origin(kind), typing.get_args(kind)
    if hasattr(kind, "from_json"):
        return kind.from_json(value)
    if dataclasses.is_dataclass(kind):
        hints = typing.get_type_hints(kind)
        fields = {f.name for f in dataclasses.fields(kind)}
        unknown = set(value) - fields
        if unknown:
            raise ValueError(f"{kind.__name__} has no field {', '.join(sorted(unknown))}")
        return kind(**{name: from_json(hints[name], v) for name, v in value.items()})
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        return from_json(next(p for p in parts if p is not type(None)), value)
    if origin is tuple:
        if len(parts) == 2 and parts[1] is Ellipsis:
            return tuple(from_json(parts[0], x) for x in value)
        return tuple(from_json(p, x) for p, x in zip(parts, value, strict=True))
    if kind is float and isinstance(value, int):
        return float(value)
    return value
