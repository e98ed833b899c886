"""Registries by name, in python-can's style: a table of ``name -> "module:Class"``, each
class imported only when it is asked for, so one backend's import cost or missing extra
never touches another.

    TRANSPORTS: Registry[Transport] = Registry("transport", {
        "lcm": "gesture_teleop.protocol.transports.lcm_transport:LcmTransport", ...
    }, base=Transport)
    cls = TRANSPORTS.load("lcm")            # imports lcm_transport now
    sorted(TRANSPORTS), "can" in TRANSPORTS  # the names, without importing anything

Transports (protocol/transports), the endpoint's robots and scenes (sim_endpoint/robots,
sim_endpoint/scenes) and the daemon's teleop profiles (daemon/policy/profiles) are each
one such table.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar, cast

T = TypeVar("T")


class UnknownName(ValueError):
    """A name that is not in the registry (the message lists the known ones)."""


class Registry(Mapping[str, str], Generic[T]):
    """An immutable ``name -> "module:Class"`` table whose classes load on demand.

    As a mapping it gives each name's "module:Class" string (the import rules read those
    strings, tests/support/import_rules.py). ``load`` imports one and returns the class,
    checked to be a subclass of ``base`` when one is given.
    """

    def __init__(self, kind: str, entries: Mapping[str, str], base: type[T] | None = None):
        for name, spec in entries.items():
            module, sep, attr = spec.partition(":")
            if not (module and sep and attr):
                raise ValueError(f"{kind} {name!r}: {spec!r} is not 'module:Class'")
        self.kind = kind
        self.base = base
        self._entries = dict(entries)
        self._loaded: dict[str, type[T]] = {}

    def __getitem__(self, name: str) -> str:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {self._entries!r})"

    def check(self, name: str) -> str:
        """``name`` itself if it is registered, else UnknownName listing the known ones."""
        if name not in self._entries:
            known = ", ".join(sorted(self._entries))
            raise UnknownName(f"unknown {self.kind} {name!r}; known: {known}")
        return name

    def load(self, name: str) -> type[T]:
        """The class registered as ``name``, imported now (once)."""
        loaded = self._loaded.get(self.check(name))
        if loaded is not None:
            return loaded
        module, _, attr = self._entries[name].partition(":")
        found = getattr(importlib.import_module(module), attr)
        if not isinstance(found, type) or (
            self.base is not None and not issubclass(found, self.base)
        ):
            wanted = self.base.__name__ if self.base is not None else "class"
            raise TypeError(f"{self.kind} {name!r}: {self._entries[name]} is not a {wanted}")
        cls = cast("type[T]", found)
        self._loaded[name] = cls
        return cls
