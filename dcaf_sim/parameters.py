"""One declared key of a config table: name, unit, meaning, default and the check of its value.

The gas laws and profiles (:mod:`dcaf_sim.gas.schema`) and the N-body integrators
(:attr:`dcaf_sim.integrators.base.Integrator.options`) declare the keys they take
as :class:`Parameter` objects; the config validates with them, so a key is
declared once, by what uses it.
"""

import math
from dataclasses import dataclass, replace

from dcaf_sim.timesteps import is_power_of_two

__all__ = ["Parameter", "check_values"]


@dataclass(frozen=True)
class Parameter:
    """One key: name, unit, meaning and the check of its value.

    ``kind``: "number" (bounds ``minimum`` (``strict``: >, else >=) and ``maximum``
    (<)), "integer" (bound ``minimum``), "power_of_two" (Myr), "choice" (one of
    ``choices``), "path" (a non-empty string; a config resolves it against its
    directory), "array" (a 1-D sequence of numbers, checked by its user) or
    "mapping" (a table). ``auto``: the string "auto" is accepted too (the user
    derives the value). ``required``: the owner needs it; otherwise ``default``
    (None: absent unless given). ``in_model``: a run records its value in its
    model description (RUN.h5 ``model``).
    """

    name: str
    unit: str = ""
    description: str = ""
    kind: str = "number"
    minimum: float | None = None
    strict: bool = False
    maximum: float | None = None
    choices: tuple = ()
    default: object = None
    required: bool = False
    in_model: bool = False
    auto: bool = False

    def but(self, **changes):
        """A copy with ``changes`` (e.g. ``required=True``, ``strict=False``)."""
        return replace(self, **changes)

    def check(self, value):
        """``value`` checked and converted (float for numbers); ValueError naming the key."""
        if self.auto and value == "auto":
            return "auto"
        auto = ' or "auto"' if self.auto else ""
        u = f" ({self.unit})" if self.unit else ""
        if self.kind == "number":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{self.name} must be a number{u}{auto}, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{self.name} must be finite{u}, got {value!r}")
            if self.minimum is not None:
                if self.strict and not value > self.minimum:
                    raise ValueError(f"{self.name} must be > {self.minimum:g}{u}, got {value!r}")
                if not self.strict and not value >= self.minimum:
                    raise ValueError(f"{self.name} must be >= {self.minimum:g}{u}, got {value!r}")
            if self.maximum is not None and not value < self.maximum:
                raise ValueError(f"{self.name} must be < {self.maximum:g}{u}, got {value!r}")
            return value
        if self.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{self.name} must be an integer{auto}, got {value!r}")
            if self.minimum is not None and value < self.minimum:
                raise ValueError(f"{self.name} must be >= {self.minimum:g}, got {value!r}")
            return int(value)
        if self.kind == "power_of_two":
            if isinstance(value, bool) or not is_power_of_two(value):
                raise ValueError(
                    f"{self.name} must be a power of two in Myr (e.g. 0.015625 = 1/64){auto}, "
                    f"got {value!r}"
                )
            return float(value)
        if self.kind == "choice":
            if value not in self.choices:
                raise ValueError(
                    f"{self.name} must be one of {', '.join(map(repr, self.choices))}, "
                    f"got {value!r}"
                )
            return value
        if self.kind == "path":
            if not isinstance(value, str) or not value:
                raise ValueError(f"{self.name} must be a path string, got {value!r}")
            return value
        if self.kind == "mapping":
            if not isinstance(value, dict):
                raise ValueError(f"{self.name} must be a table, got {value!r}")
            return value
        return value  # "array": its user checks shape and values


def check_values(parameters, values):
    """``values`` (dict) checked against ``parameters``, defaults filled in.

    Unknown keys, missing required keys and bad values each raise one ValueError
    naming the key.
    """
    known = {p.name: p for p in parameters}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)}; known: {', '.join(known)}")
    out = {}
    for name, p in known.items():
        if name in values and values[name] is not None:
            out[name] = p.check(values[name])
        elif p.required:
            raise ValueError(f"needs {name}")
        elif p.default is not None:
            out[name] = p.default
    return out
