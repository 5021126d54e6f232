"""Named registries: the one list of each kind of pluggable part of a run.

A :class:`Registry` maps names (what a config or the command line says) to the
things they name: N-body integrators (:data:`dcaf_sim.integrators.INTEGRATORS`),
gas profiles and time laws (:data:`dcaf_sim.gas.PROFILES`,
:data:`dcaf_sim.gas.LAWS`), birth models (:data:`dcaf_sim.formation.BIRTH_MODELS`) and
grid presets (:data:`dcaf_sim.grid.presets.PRESETS`).
Command-line choices, config validation, defaults, citations and provenance are
read from these registries, never from a list of their own.

An entry is an object or a ``"module:attribute"`` string imported the first time
it is looked up, so that a registry can name AMUSE-backed classes without
importing AMUSE. Adding a part is one module and one line in its registry;
:meth:`Registry.register` adds one at run time (a plugin, or a test's
throw-away part), :meth:`Registry.registered` for the duration of a ``with``.
"""

import contextlib
import importlib
from collections.abc import Mapping

__all__ = ["Registry"]


class Registry(Mapping):
    """An ordered, read-mostly mapping name -> part, resolved on lookup.

    Parameters
    ----------
    kind : str
        What the entries are, for error messages ("integrator", "gas profile").
    entries : dict
        name -> object or ``"module:attribute"``; the order is that of the choices
        offered to users (the first is not implied to be a default).
    """

    def __init__(self, kind, entries):
        self.kind = kind
        self._entries = dict(entries)

    def __getitem__(self, name):
        target = self._entries[name]
        if isinstance(target, str) and ":" in target:
            module, _, attribute = target.partition(":")
            target = getattr(importlib.import_module(module), attribute)
            self._entries[name] = target
        return target

    def __iter__(self):
        return iter(self._entries)

    def __len__(self):
        return len(self._entries)

    def names(self):
        """The registered names, in order (tuple of str)."""
        return tuple(self._entries)

    def get_named(self, name, *, key=None):
        """The part ``name``; else ValueError "<key> must be one of ..., got ..."."""
        if not isinstance(name, str) or name not in self._entries:
            raise ValueError(
                f"{key or self.kind} must be one of {', '.join(map(repr, self.names()))}, "
                f"got {name!r}"
            )
        return self[name]

    def register(self, name, target, *, replace=False):
        """Add ``name`` -> ``target`` (an object or ``"module:attribute"``)."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if name in self._entries and not replace:
            raise ValueError(f"{self.kind} {name!r} is registered already")
        self._entries[name] = target

    def unregister(self, name):
        """Remove ``name`` (KeyError if absent)."""
        del self._entries[name]

    @contextlib.contextmanager
    def registered(self, name, target):
        """Register ``name`` for the duration of a ``with`` block (tests, plugins)."""
        self.register(name, target)
        try:
            yield target
        finally:
            self.unregister(name)

    def __repr__(self):
        return f"Registry({self.kind!r}, {list(self._entries)})"
