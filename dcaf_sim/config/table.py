"""Typed access to one table of a run config, with errors that name the file, table and key."""

import math
from pathlib import Path

from dcaf_sim import timesteps

__all__ = ["ConfigTable"]


class ConfigTable:
    """Typed access to one table of the config, with errors that name the key."""

    def __init__(self, d, name, where):
        if not isinstance(d, dict):
            raise ValueError(f"{where}: [{name}] must be a table, got {type(d).__name__}")
        self.d = d
        self.name = name
        self.where = where
        self.used = set()

    def err(self, key, problem):
        return ValueError(f"{self.where}: [{self.name}] {key} {problem}")

    def has(self, key):
        return key in self.d

    def number(self, key, *, default=None, unit="", minimum=None, strict=False, maximum=None):
        self.used.add(key)
        if key not in self.d:
            return default
        v = self.d[key]
        u = f" ({unit})" if unit else ""
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.err(key, f"must be a number{u}, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(key, f"must be finite{u}, got {v!r}")
        if minimum is not None:
            if strict and not v > minimum:
                raise self.err(key, f"must be > {minimum:g}{u}, got {v!r}")
            if not strict and not v >= minimum:
                raise self.err(key, f"must be >= {minimum:g}{u}, got {v!r}")
        if maximum is not None and not v < maximum:
            raise self.err(key, f"must be < {maximum:g}{u}, got {v!r}")
        return v

    def integer(self, key, *, default=None, minimum=0):
        self.used.add(key)
        if key not in self.d:
            return default
        v = self.d[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(key, f"must be an integer, got {v!r}")
        if v < minimum:
            raise self.err(key, f"must be >= {minimum}, got {v!r}")
        return int(v)

    def choice(self, key, choices, *, default=None):
        self.used.add(key)
        if key not in self.d:
            return default
        v = self.d[key]
        if v not in choices:
            raise self.err(key, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
        return v

    def power_of_two(self, key, *, default=None, allow_auto=False):
        self.used.add(key)
        if key not in self.d:
            return default
        v = self.d[key]
        if allow_auto and v == "auto":
            return "auto"
        auto = ' or "auto"' if allow_auto else ""
        if (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or not timesteps.is_power_of_two(v)
        ):
            raise self.err(
                key, f"must be a power of two in Myr (e.g. 0.015625 = 1/64){auto}, got {v!r}"
            )
        return float(v)

    def path(self, key, base_dir):
        self.used.add(key)
        if key not in self.d:
            return None
        v = self.d[key]
        if not isinstance(v, str) or not v:
            raise self.err(key, f"must be a path string, got {v!r}")
        p = Path(v).expanduser()
        if not p.is_absolute():
            p = base_dir / p
        if not p.exists():
            raise self.err(key, f"file {p} does not exist")
        return str(p.resolve())

    def require(self, key, why):
        if key not in self.d:
            raise ValueError(f"{self.where}: [{self.name}] needs {key} ({why})")

    def check_unknown(self, allowed):
        unknown = set(self.d) - set(allowed)
        if unknown:
            raise ValueError(
                f"{self.where}: [{self.name}] unknown key(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(sorted(allowed))}"
            )
