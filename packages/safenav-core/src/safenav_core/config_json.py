"""Frozen config dataclasses to JSON and back: the one path every SafeNav config takes.

    data = config_to_json(config)              # plain dicts, lists and numbers (json.dumps-able)
    same = config_from_json(type(config), data)

A config class gets ``to_json`` / ``from_json`` methods over these two by inheriting
:class:`JsonConfig`.

``config_from_json`` is strict: an unknown field is a ``ValueError`` naming the class and the
field; JSON lists become tuples where the field is a tuple; a field whose type is a dataclass
(or an optional one) is rebuilt recursively. Each dataclass's own ``__post_init__`` then checks
the values, so a hand-edited file fails with the config's own message.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, Self, TypeVar

__all__ = ["LOAD_ERRORS", "JsonConfig", "config_from_json", "config_to_json"]

T = TypeVar("T")

LOAD_ERRORS = (KeyError, TypeError, AttributeError, IndexError, OverflowError, RecursionError)
"""What restoring a malformed (but well-formed JSON) config or learner state can raise; the
loaders turn them into ``ValueError`` naming the file."""


def config_to_json(config: Any) -> dict[str, Any]:
    """``dataclasses.asdict`` of a config instance (nested dataclasses become dicts)."""
    if not (dataclasses.is_dataclass(config) and not isinstance(config, type)):
        raise TypeError(f"config_to_json needs a dataclass instance, got {type(config).__name__}")
    return dataclasses.asdict(config)


def config_from_json(cls: type[T], data: Mapping[str, Any]) -> T:
    """Build dataclass ``cls`` from :func:`config_to_json` output (see the module docstring)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{cls.__name__} JSON must be an object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s) {unknown}")
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        hint = hints[key]
        nested = [
            a
            for a in (hint, *typing.get_args(hint))
            if isinstance(a, type) and dataclasses.is_dataclass(a)
        ]
        if nested and isinstance(value, Mapping):  # a nested config, e.g. goal_frame
            kwargs[key] = config_from_json(nested[0], value)
            continue
        origins = {typing.get_origin(hint)} | {typing.get_origin(a) for a in typing.get_args(hint)}
        if isinstance(value, list) and tuple in origins:
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


class JsonConfig:
    """Mixin of a frozen config dataclass: its ``to_json`` / ``from_json`` round trip."""

    def to_json(self) -> dict[str, Any]:
        """The config as plain JSON values (:func:`config_to_json`)."""
        return config_to_json(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Self:
        """Rebuild a config from :meth:`to_json` output; unknown fields raise ``ValueError``
        (:func:`config_from_json`)."""
        return config_from_json(cls, data)
