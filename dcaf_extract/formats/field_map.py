"""The field map of a generic yt dataset: which yt fields are the gas and the stars.

:class:`FieldMap` (or a TOML file read by :func:`load_field_map`) tells the generic
reader (:mod:`dcaf_extract.formats.generic`) which yt fields hold the gas mass,
position, density (and optionally potential, velocity, smoothing length), and which
particle type and fields are the stars; nothing else is assumed about the code.
"""

import operator
from dataclasses import asdict, dataclass, field
from pathlib import Path

__all__ = ["OPERATORS", "FieldMap", "load_field_map"]

#: The comparisons ``star_where`` may use.
OPERATORS = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


def load_field_map(path):
    """Read a :class:`FieldMap` from a TOML file (keys: the FieldMap attributes).

    Example file for an AREPO run::

        gas_mass = ["PartType0", "Masses"]
        gas_position = ["PartType0", "Coordinates"]
        gas_density = ["PartType0", "Density"]
        star_type = "PartType4"
        star_id = "ParticleIDs"
        star_position = "Coordinates"
        star_velocity = "Velocities"
        star_mass = "Masses"
    """
    import tomllib

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            d = tomllib.load(fh)
    except FileNotFoundError:
        raise FileNotFoundError(f"field map {path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"field map {path}: not valid TOML: {exc}") from None
    return FieldMap.from_dict(d, source=f"field map {path}")


def _field(value, name="field"):
    if value is None:
        return None
    if isinstance(value, str):
        return ("gas", value)
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"{name}: a yt field is (field_type, field_name), got {value!r}")
    value = tuple(value)
    if len(value) != 2 or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{name}: a yt field is (field_type, field_name), got {value!r}")
    return value


def _vector(value, name="field"):
    """A vector field: one (type, name) field of shape (n, 3), or three scalar fields."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"{name}: a vector field is (type, name) or three of them, got {value!r}")
    value = tuple(value)
    if len(value) == 2 and all(isinstance(v, str) for v in value):
        return value
    if len(value) == 3:
        return tuple(_field(v, name) for v in value)
    raise ValueError(f"{name}: a vector field is (type, name) or three of them, got {value!r}")


#: FieldMap keys whose value is one name (or None)
_TEXT_KEYS = ("star_type", "star_id", "star_mass", "star_formation_time", "potential_unit",
              "formation_time_unit")  # fmt: skip


@dataclass(frozen=True)
class FieldMap:
    """Which yt fields hold the quantities D-CAF needs.

    Attributes
    ----------
    gas_mass, gas_density : (field_type, field_name)
    gas_position : (type, name) of an (n, 3) field, or three scalar fields
    gas_potential : field or None
        Specific gravitational potential.
    gas_velocity : vector field or None
    gas_smoothing_length : field or None
        SPH smoothing length or cell size.
    star_type : str or None
        Particle type of the stars; None when the run has none.
    star_id, star_mass, star_formation_time : str
        Field names within ``star_type`` (``star_formation_time`` may be None).
    star_position, star_velocity : str or three str
        A vector field name, or three scalar field names, within ``star_type``.
    star_where : (field name, operator, value) or None
        Keep only the particles of ``star_type`` for which ``field operator value``
        holds (operators ``== != < <= > >=``, on the field's values in yt's units), e.g.
        ``("particle_csgm", "==", 0)`` for TORCH, whose sinks share the particle type.
    potential_unit : str or None
        Unit of ``gas_potential`` when yt has none for it (e.g. "code_velocity**2").
    formation_time_unit : str or None
        Unit of ``star_formation_time`` when yt has none for it (e.g. "code_time").
    load_kwargs : dict
        Keywords for ``yt.load`` (e.g. ``unit_base``, ``bounding_box``).
    """

    gas_mass: tuple = ("gas", "mass")
    gas_position: tuple = (("gas", "x"), ("gas", "y"), ("gas", "z"))
    gas_density: tuple = ("gas", "density")
    gas_potential: tuple | None = None
    gas_velocity: tuple | None = None
    gas_smoothing_length: tuple | None = None
    star_type: str | None = None
    star_id: str = "particle_index"
    star_position: tuple | str = (
        "particle_position_x",
        "particle_position_y",
        "particle_position_z",
    )
    star_velocity: tuple | str = (
        "particle_velocity_x",
        "particle_velocity_y",
        "particle_velocity_z",
    )
    star_mass: str = "particle_mass"
    star_formation_time: str | None = None
    star_where: tuple | None = None
    potential_unit: str | None = None
    formation_time_unit: str | None = None
    load_kwargs: dict = field(default_factory=dict)

    def __post_init__(self):
        set_ = object.__setattr__
        for name in ("gas_mass", "gas_density", "gas_potential", "gas_smoothing_length"):
            set_(self, name, _field(getattr(self, name), name))
        for name in ("gas_position", "gas_velocity"):
            set_(self, name, _vector(getattr(self, name), name))
        for name in _TEXT_KEYS:
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise ValueError(f"{name} must be a name (a string), got {v!r}")
        if not isinstance(self.load_kwargs, dict):
            raise ValueError(f"load_kwargs must be a table, got {self.load_kwargs!r}")
        if self.star_where is not None:
            where = tuple(self.star_where)
            if len(where) != 3 or not isinstance(where[0], str) or where[1] not in OPERATORS:
                raise ValueError(
                    "star_where must be (field name, operator, value) with an operator of "
                    f"{' '.join(OPERATORS)}, got {self.star_where!r}"
                )
            set_(self, "star_where", where)
        for name in ("star_position", "star_velocity"):
            v = getattr(self, name)
            if not isinstance(v, str):
                v = tuple(v) if isinstance(v, (list, tuple)) else ()
                if len(v) != 3 or not all(isinstance(x, str) for x in v):
                    raise ValueError(
                        f"{name} must be a field name or three field names, "
                        f"got {getattr(self, name)!r}"
                    )
            set_(self, name, v)

    @classmethod
    def from_dict(cls, d, *, source="field map"):
        """Build from a plain dict (e.g. parsed TOML/JSON); lists become tuples.

        Raises ValueError naming ``source`` and any key that is not a field.
        """
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; known: {sorted(known)}")
        try:
            return cls(**d)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None

    def to_dict(self):
        """Plain dict (for provenance)."""
        return asdict(self)

    @classmethod
    def gadget_like(cls, *, gas="PartType0", stars="PartType5", potential=True, **overrides):
        """Map for Gadget/GIZMO/AREPO-style HDF5 on-disk fields (Masses, Coordinates, ...)."""
        d = {
            "gas_mass": (gas, "Masses"),
            "gas_position": (gas, "Coordinates"),
            "gas_density": (gas, "Density"),
            "gas_velocity": (gas, "Velocities"),
            "gas_smoothing_length": (gas, "SmoothingLength"),
            "gas_potential": (gas, "Potential") if potential else None,
            "potential_unit": "code_velocity**2" if potential else None,
            "star_type": stars,
            "star_id": "ParticleIDs",
            "star_position": "Coordinates",
            "star_velocity": "Velocities",
            "star_mass": "Masses",
        }
        d.update(overrides)
        return cls(**d)
