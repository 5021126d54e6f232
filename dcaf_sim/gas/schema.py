"""The one schema of the gas keys: every ``[gas]`` key, its unit, bounds and meaning.

A ``[gas]`` table (a run config's, a grid realization's, the background record in
a RUN.h5) is ``law`` (a :data:`~dcaf_sim.gas.registry.LAWS` name, required),
``profile`` (a :data:`~dcaf_sim.gas.registry.PROFILES` name, default "plummer"),
the parameters of that law and that profile (each declared once, here, as a
:class:`Parameter`, and listed by the class that takes it) and two keys every law
accepts (:data:`COMMON`): ``t_ff`` (model metadata) and, for a law that has no
``t_ge`` of its own, ``t_ge`` (it then only ends gradual star formation).

:func:`split_gas_table` checks a table's keys (unknown and missing keys each one
ValueError naming them); the values are checked once, by the law or profile that
takes them (:func:`check_values`, called by their constructors).
:func:`upgrade_gas_table` reads tables written with the former names (``model``
for ``law``, ``after = "model"`` for ``after = "parameterized"``), so run files
made before the renaming resume.
"""

from dcaf_sim.parameters import Parameter, check_values

from .registry import DEFAULT_PROFILE, LAWS, PROFILES

__all__ = [
    "Parameter",
    "GAS_PARAMETERS",
    "COMMON",
    "TABLE_AFTER",
    "gas_parameter",
    "check_values",
    "split_gas_table",
    "upgrade_gas_table",
]


#: What a tabulated background does past the end of its table (docs/method.md 2.1.1):
#: follow the parameterized (two-phase) law fitted to the same series, hold, or refuse.
TABLE_AFTER = ("parameterized", "hold", "error")

_ALL = (
    Parameter("M0", "Msun", "gas mass at t0", minimum=0, strict=True),
    Parameter("R_pl0", "pc", "gas scale radius at t0", minimum=0, strict=True),
    Parameter(
        "t_ge",
        "Myr",
        "start of gas expulsion (end of gradual formation)",
        minimum=0,
        in_model=True,
    ),
    Parameter(
        "t_exp",
        "Myr",
        "e-folding time of R_pl after t_ge",
        minimum=0,
        strict=True,
        in_model=True,
    ),
    Parameter(
        "F_ret_max", "", "peak retention at the calibration shell", minimum=1, in_model=True
    ),
    Parameter(
        "f_cal",
        "",
        "calibration shell mass fraction",
        minimum=0,
        strict=True,
        maximum=1,
        default=0.1,
    ),
    Parameter("Mdot", "Msun/Myr", "gas mass rate during the collapse", default=0.0),
    Parameter(
        "tau_M",
        "Myr",
        "e-folding time of the mass after t_ge (0: removal)",
        minimum=0,
        in_model=True,
    ),
    Parameter("table", "", "gas_table.ecsv (t, M_pl, R_pl) or its directory", kind="path"),
    Parameter("t", "Myr", "times of a gas table (since t0)", kind="array"),
    Parameter("M_pl", "Msun", "masses of a gas table", kind="array"),
    Parameter("R_pl", "pc", "scale radii of a gas table", kind="array"),
    Parameter(
        "after",
        "",
        "past the table's end",
        kind="choice",
        choices=TABLE_AFTER,
        default="parameterized",
    ),
    Parameter("continuation", "", "the parameterized law after a table", kind="mapping"),
    Parameter("table_end_myr", "Myr", "last time of a gas table (a record)"),
    Parameter(
        "t_ff", "Myr", "free-fall time (model metadata)", minimum=0, strict=True, in_model=True
    ),
)

#: every gas key: name -> :class:`Parameter`
GAS_PARAMETERS = {p.name: p for p in _ALL}

#: keys every law accepts besides its own (t_ge only where the law has none)
COMMON = (GAS_PARAMETERS["t_ff"], GAS_PARAMETERS["t_ge"])


def gas_parameter(name, **changes):
    """The :class:`Parameter` ``name`` of :data:`GAS_PARAMETERS`, with ``changes``."""
    return GAS_PARAMETERS[name].but(**changes) if changes else GAS_PARAMETERS[name]


def split_gas_table(d):
    """(profile class, law class, profile keys, law keys, common keys) of a gas table.

    ``d``: a ``[gas]``-like dict in the current names (:func:`upgrade_gas_table`).
    Raises ValueError naming unknown keys, a missing ``law`` or a missing required
    key; the values themselves are checked by the law and the profile.
    """
    if not isinstance(d, dict):
        raise ValueError(f"a gas table must be a mapping, got {type(d).__name__}")
    if "law" not in d:
        raise ValueError(f"law is required: one of {', '.join(map(repr, LAWS.names()))}")
    law = LAWS.get_named(d["law"], key="law")
    profile = PROFILES.get_named(d.get("profile", DEFAULT_PROFILE), key="profile")
    own = {p.name for p in law.parameters}
    common = {p.name for p in COMMON} - own
    allowed = {"law", "profile", *own, *(p.name for p in profile.parameters), *common}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ValueError(
            f"unknown key(s) {', '.join(unknown)} for law {d['law']!r}; known: "
            f"{', '.join(sorted(allowed))}"
        )
    for p in (*law.parameters, *profile.parameters):
        if p.required and p.name not in d:
            raise ValueError(f"needs {p.name} (law {d['law']!r})")
    profile_keys = {p.name for p in profile.parameters}
    return (
        profile,
        law,
        {k: v for k, v in d.items() if k in profile_keys},
        {k: v for k, v in d.items() if k in own},
        {k: v for k, v in d.items() if k in common},
    )


#: former key names of a gas table -> current ones
FORMER_KEYS = {"model": "law"}
#: former values of ``after`` -> current ones
FORMER_AFTER = {"model": "parameterized"}


def upgrade_gas_table(d):
    """A gas table (or background record) with the former names replaced; a new dict.

    ``model`` becomes ``law`` and ``after = "model"`` becomes ``after =
    "parameterized"``, and a table without ``profile`` gets the default one (the
    only profile before there were others); a table that gives both a former and a
    current name is left for the checks to refuse.
    Anything that is not a dict is returned unchanged.
    """
    if not isinstance(d, dict):
        return d
    out = {}
    for k, v in d.items():
        new = FORMER_KEYS.get(k, k)
        if new != k and new in d:
            out[k] = v  # both names: the unknown-key check names the former one
            continue
        out[new] = v
    if isinstance(out.get("after"), str):
        out["after"] = FORMER_AFTER.get(out["after"], out["after"])
    if "law" in out:
        out.setdefault("profile", DEFAULT_PROFILE)
    return out
