"""The run configuration (TOML), validated completely before anything runs.

A run config has three tables, ``[gas]``, ``[stars]`` and ``[run]``, plus two
optional entries: ``name`` (a label) and ``[model]`` (free-form numbers and
strings stored with the run as the description of its model, e.g. t_ff and SFE
from a grid). In dcaf_sim a *model* is always one point of parameter space (the
parameters of a cluster: a grid's model, an extraction's benchmark); a run is one
realization of it (one seed). The gas of a model is its background, a profile
with a time *law* (``[gas] model`` is the former name of ``law`` and is still
read, with a note in its errors).
Unknown keys, wrong types, bad signs and missing files are each one
``ValueError`` that names the file, the table and the key. Relative paths are
relative to the config file. Times are Myr on the run clock (t = 0 is t0, the
first star's birth), masses Msun, lengths pc.

``[gas]`` (the background, docs/method.md section 2.1): a radial profile whose mass
and scale radius follow a time law. ``law`` (required) names one of
:data:`dcaf_sim.gas.LAWS` ("parameterized", "tabulated", "static", "decaying";
``model`` is its former name and is still read), ``profile`` one of
:data:`dcaf_sim.gas.PROFILES` (default "plummer"); the other keys are those the law
and the profile declare, each once with its unit, bounds and meaning in
:mod:`dcaf_sim.gas.schema` (docs/config.md lists them). ``parameters =
"bootstrap"`` draws the parameterized law's keys from one resample of an
extraction's bootstrap.ecsv (:mod:`dcaf_sim.config.bootstrap_draws`; docs/method.md
section 1.7).

``[stars]`` (star formation, docs/method.md section 2.2)
    start       one of :data:`dcaf_sim.formation.BIRTH_MODELS`: "gradual" (default) |
                "virial"; each model takes the keys below that it declares
                (:attr:`BirthModel.keys <dcaf_sim.formation.BirthModel.keys>`) and its
                own (:attr:`BirthModel.options <dcaf_sim.formation.BirthModel.options>`)
    mass_total  stellar mass, Msun (> 0)
    n_stars     number of stars (integer >= 1, optional)
    imf         "kroupa" (default; 0.08-150 Msun) | "equal". kroupa: give
                mass_total or n_stars; equal: n_stars (mass_total optional,
                default 1 Msun per star)
    eta_r       R_pl,* / R_pl,gas(t0) (> 0, default 0.5; gradual)
    eta_sigma   sigma0 / sqrt(G M_gas(t0) / R_pl,gas(t0)) (>= 0, default 0.3; gradual)
    kappa_sigma exponent of sigma_1D(r) ~ r^((2 - kappa_sigma)/2) (default 1.8; gradual)
    births      births.ecsv (or its directory): birth times from the table (gradual)
    births_masses       "table" (default) | "kroupa" | "equal": masses with ``births``
    births_phase_space  "sampled" (default: drawn as docs/method.md section 2.2 does) |
                        "table" (recorded positions and velocities), with ``births``
    t_form_start, t_form_end   constant-rate window, Myr (gradual without births;
                default 0 and [gas] t_ge)

``[run]``: the keys of every run, then those of the chosen integrator (each
integrator declares its own, with their defaults: :attr:`Integrator.options
<dcaf_sim.integrators.base.Integrator.options>`; another integrator's key is refused)
    integrator  one of :data:`dcaf_sim.integrators.INTEGRATORS`: "ph4" (default) |
                "petar"
    t_end       end of the run, Myr (> 0, a multiple of dt_output; required)
    dt_output   output cadence, Myr (a power of two, default 0.25)
    seed        integer >= 0 (required); with the config it fixes the realization
    dt_bridge   "auto" (default: :mod:`dcaf_sim.timesteps`) or a power of two, Myr,
                <= dt_output
    eta_bridge  accuracy parameter of the "auto" rule (> 0, default 0.1)
    dt_bridge_min, dt_bridge_max   bounds of the rule, powers of two in Myr
                (defaults 2^-12 and dt_output)
    checkpoint_every  outputs between checkpoints (integer >= 1, default 8)
    channel     AMUSE worker channel "sockets" | "mpi" (default: $DCAF_AMUSE_CHANNEL
                or sockets)
  ph4:
    softening   Plummer softening, pc (>= 0, default 0.005)
    initial_timestep_fac  ph4's timestep fraction after a recommit (> 0, default 0.25)
  petar:
    softening   Plummer softening, pc (>= 0, default 0: PeTar resolves close
                encounters inside its changeover radii instead)
    r_bin, r_out  PeTar's group and outer changeover radii, pc: "auto" (default:
                PeTar's own rule, docs/method.md section 2.3.1) or numbers
    dt_soft     PeTar tree step, Myr: "auto" (default: PeTar's rule, at most the
                smallest Bridge step) or a power of two dividing every Bridge step

See docs/config.md for an example.
"""

import copy
import functools
import logging
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from dcaf_sim import timesteps
from dcaf_sim.config import paths
from dcaf_sim.config.bootstrap_draws import resolve_config as resolve_bootstrap
from dcaf_sim.config.table import ConfigTable as _Table
from dcaf_sim.formation.plans import BIRTH_MODELS, FORMATION_KEYS
from dcaf_sim.gas.registry import DEFAULT_PROFILE, LAWS, PROFILES
from dcaf_sim.gas.schema import COMMON, GAS_PARAMETERS, split_gas_table, upgrade_gas_table
from dcaf_sim.integrators.base import DEFAULT_INTEGRATOR, INTEGRATORS
from dcaf_sim.parameters import check_values

log = logging.getLogger(__name__)

#: The most outputs a run may have (t_end / dt_output): a run file holds a snapshot of
#: every star at each (the paper's 25 Myr at dt_output = 0.25 Myr are 100)
MAX_OUTPUTS = 1_000_000

__all__ = [
    "GasConfig",
    "StarsConfig",
    "RunSettings",
    "RunConfig",
    "load_config",
    "PATH_KEYS",
]

#: (table, key) of the config entries that are paths: stored relative to the run file
PATH_KEYS = (
    *(("gas", p.name) for p in GAS_PARAMETERS.values() if p.kind == "path"),
    ("stars", "births"),
    ("model", "source"),
    ("model", "bootstrap_file"),
)


@dataclass(frozen=True, eq=False)
class GasConfig:
    """The ``[gas]`` table: a time law, a radial profile and the keys given.

    ``values`` holds the keys given (checked; paths absolute), without the
    defaults the law fills in; each is also an attribute (``gas.t_ge``, None when
    not given). :attr:`background` is the background they make, built once.
    """

    law: str
    profile: str = DEFAULT_PROFILE
    values: dict = field(default_factory=dict)

    def __getattr__(self, name):
        if not name.startswith("_") and name in GAS_PARAMETERS | self.parameters():
            return self.values.get(name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def parameters(self):
        """The :class:`~dcaf_sim.gas.schema.Parameter` of each key it may hold, by name."""
        law, profile = LAWS[self.law], PROFILES[self.profile]
        return {p.name: p for p in (*COMMON, *profile.parameters, *law.parameters)}

    def __eq__(self, other):
        if not isinstance(other, GasConfig):
            return NotImplemented
        return (self.law, self.profile, self.values) == (other.law, other.profile, other.values)

    __hash__ = None

    def to_dict(self):
        """The table as a config holds it: law, profile and the keys given."""
        return {"law": self.law, "profile": self.profile, **copy.deepcopy(self.values)}

    def background_dict(self):
        """The dict for :func:`dcaf_sim.gas.background.background_from_dict`."""
        return self.to_dict()

    @functools.cached_property
    def background(self):
        """The :class:`dcaf_sim.gas.background.Background` of this table (built once).

        A law that reads files (a gas table) reads them here: its errors name the
        ``[gas]`` key of the file (``[gas] table: RUN/gas.ecsv: missing column 't'``).
        """
        from dcaf_sim.gas.background import background_from_dict

        try:
            return background_from_dict(self.to_dict())
        except ValueError as exc:
            keys = ", ".join(self.input_files())
            if not keys:
                raise
            raise ValueError(f"[gas] {keys}: {exc}") from None

    def input_files(self):
        """The files its law reads: label -> path (e.g. the gas table)."""
        return LAWS[self.law].input_files(self.values)


@dataclass(frozen=True)
class StarsConfig:
    """The ``[stars]`` table (module docstring for units).

    ``options`` holds the birth model's own keys (:attr:`BirthModel.options
    <dcaf_sim.formation.BirthModel.options>`), defaults filled in; each is also an
    attribute.
    """

    start: str = "gradual"
    mass_total: float | None = None
    n_stars: int | None = None
    imf: str = "kroupa"
    eta_r: float = 0.5
    eta_sigma: float = 0.3
    kappa_sigma: float = 1.8
    births: str | None = None
    births_masses: str = "table"
    births_phase_space: str = "sampled"
    t_form_start: float = 0.0
    t_form_end: float | None = None
    options: dict = field(default_factory=dict)

    def __getattr__(self, name):
        options = self.__dict__.get("options", {})
        if name in options:
            return options[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@dataclass(frozen=True)
class RunSettings:
    """The ``[run]`` table (module docstring for units).

    ``options`` holds the chosen integrator's own keys (:attr:`Integrator.options
    <dcaf_sim.integrators.base.Integrator.options>`), defaults filled in; each is
    also an attribute (``run.softening``).
    """

    t_end: float
    seed: int
    integrator: str = DEFAULT_INTEGRATOR
    dt_output: float = 0.25
    dt_bridge: str | float = "auto"
    eta_bridge: float = timesteps.DEFAULT_ETA
    dt_bridge_min: float = timesteps.DEFAULT_DT_MIN
    dt_bridge_max: float | None = None
    checkpoint_every: int = 8
    channel: str | None = None
    options: dict = field(default_factory=dict)

    def __getattr__(self, name):
        options = self.__dict__.get("options", {})
        if name in options:
            return options[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def n_outputs(self):
        """Number of output intervals (outputs after t = 0)."""
        return round(self.t_end / self.dt_output)

    @property
    def softening_pc(self):
        """Softening of the star-star forces, pc (the integrator's default unless given)."""
        return self.options["softening"]

    @property
    def bridge_max(self):
        """Upper bound of the Bridge step, Myr."""
        return self.dt_bridge_max if self.dt_bridge_max is not None else self.dt_output

    def to_dict(self):
        """The table as a config holds it: the common keys, then the integrator's."""
        out = {k: v for k, v in asdict(self).items() if v is not None and k != "options"}
        return {**out, **self.options}


@dataclass(frozen=True)
class RunConfig:
    """A validated run configuration: ``gas``, ``stars``, ``run``, ``name``, ``model``."""

    gas: GasConfig
    stars: StarsConfig
    run: RunSettings
    name: str = ""
    model: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d, *, base_dir=None, source=None):
        """Validate a parsed config dict (relative paths resolved against ``base_dir``)."""
        return _parse(d, base_dir=Path(base_dir) if base_dir else Path.cwd(), source=source)

    def to_dict(self, *, relative_to=None):
        """Plain dict (JSON/TOML-able; None values left out); from_dict round-trips.

        With ``relative_to`` (a directory), the paths (:data:`PATH_KEYS`) are
        written relative to it, as a run file stores them (read them back with
        ``from_dict(d, base_dir=that directory)``).
        """
        out = {"gas": self.gas.to_dict(), "run": self.run.to_dict()}
        stars = {k: v for k, v in asdict(self.stars).items() if v is not None}
        options = stars.pop("options")
        out["stars"] = stars = {**stars, **options}
        # keys that do not apply to this kind of star formation are left out
        taken = BIRTH_MODELS[self.stars.start].keys
        drop = [key for key in FORMATION_KEYS if key not in taken]
        if self.stars.births is not None:
            drop += ["imf", "t_form_start"]
        else:
            drop += ["births_masses", "births_phase_space"]
        for key in drop:
            stars.pop(key, None)
        if self.name:
            out["name"] = self.name
        if self.model:
            out["model"] = copy.deepcopy(self.model)
        if relative_to is not None:
            for table, key in PATH_KEYS:
                value = out.get(table, {}).get(key)
                if isinstance(value, str) and Path(value).is_absolute():
                    out[table][key] = paths.relative_to(value, relative_to)
        return out

    @property
    def seed(self):
        """The realization's seed."""
        return self.run.seed


def load_config(path, *, run=None):
    """Read and validate a TOML run config; ValueError naming the file on any problem.

    Parameters
    ----------
    path : path-like
    run : dict, optional
        ``[run]`` keys set over the file's (the command line's ``--seed``,
        ``--t-end``...); validated with the rest, and errors name them.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            d = tomllib.load(fh)
    except FileNotFoundError:
        raise ValueError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {path} is not valid TOML: {exc}") from None
    source = str(path)
    if run:
        if not isinstance(d.get("run", {}), dict):
            raise ValueError(f"config {path}: [run] must be a table")
        d.setdefault("run", {}).update(run)
        flags = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in run.items())
        source = f"{path} with {flags}"
    return RunConfig.from_dict(d, base_dir=path.resolve().parent, source=source)


# -- validation -------------------------------------------------------------------------


def _parse(d, *, base_dir, source):
    where = f"config {source}" if source else "config"
    if not isinstance(d, dict):
        raise ValueError(f"{where}: must be a mapping of tables, got {type(d).__name__}")
    known = {"gas", "stars", "run", "name", "model"}
    unknown = set(d) - known
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; known: "
            "[gas], [stars], [run], name, [model]"
        )
    for table in ("gas", "stars", "run"):
        if table not in d:
            raise ValueError(f"{where}: missing table [{table}]")
    former = isinstance(d["gas"], dict) and "model" in d["gas"] and "law" not in d["gas"]
    if isinstance(d["gas"], dict):  # the former names, as files made before them hold
        d = {**d, "gas": upgrade_gas_table(d["gas"])}
    # [gas] parameters = "bootstrap": one resample's values (docs/method.md section 1.7)
    d = resolve_bootstrap(d, base_dir=base_dir, where=where)
    gas = _parse_gas(_Table(d["gas"], "gas", where), base_dir, former=former)
    run = _parse_run(_Table(d["run"], "run", where))
    stars = _parse_stars(_Table(d["stars"], "stars", where), base_dir, gas)
    name = d.get("name", "")
    if not isinstance(name, str):
        raise ValueError(f"{where}: name must be a string, got {name!r}")
    model = d.get("model", {})
    if not isinstance(model, dict):
        raise ValueError(f"{where}: [model] must be a table, got {type(model).__name__}")
    for k, v in model.items():
        if isinstance(v, bool) or not isinstance(v, int | float | str):
            raise ValueError(f"{where}: [model] {k} must be a number or a string, got {v!r}")
    return RunConfig(gas=gas, stars=stars, run=run, name=name, model=dict(model))


def _parse_gas(t, base_dir, *, former=False):
    """The [gas] table: keys by the law and profile it names, each value checked once.

    The values of a law that reads no file are checked by building its background
    (kept for the run: it is built once); those of a law that reads files are
    checked here, and its background is built when the run starts.
    """
    try:
        profile_cls, law_cls, profile_values, law_values, common = split_gas_table(t.d)
    except ValueError as exc:
        note = " ([gas] model is the former name of law)" if former else ""
        raise ValueError(f"{t.where}: [gas] {exc}{note}") from None
    specs = {p.name: p for p in (*COMMON, *profile_cls.parameters, *law_cls.parameters)}
    values = {**profile_values, **law_values, **common}
    for key, value in values.items():
        if specs[key].kind == "path" or key in common or law_cls.input_files(values):
            try:
                values[key] = specs[key].check(value)
            except ValueError as exc:
                raise ValueError(f"{t.where}: [gas] {exc}") from None
        if specs[key].kind == "path":
            values[key] = _resolve_gas_path(t, key, values[key], base_dir)
    gas = GasConfig(law=law_cls.name, profile=profile_cls.name, values=values)
    if law_cls.input_files(values):
        return gas
    try:  # the values, and the law's consistency (e.g. f_cal * F_ret_max < 1)
        background = gas.background
    except ValueError as exc:
        raise ValueError(f"{t.where}: [gas] {exc}") from None
    checked = {**background.profile.to_dict(), **background.law.to_dict()}
    for key in (*profile_values, *law_values):  # as the law holds them (floats)
        if key in checked:
            values[key] = checked[key]
    return gas


#: file a [gas] path key names when it is given a directory
_FILE_IN_DIRECTORY = {"table": "gas_table.ecsv"}


def _resolve_gas_path(t, key, value, base_dir):
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = base_dir / p
    if not p.exists():
        raise t.err(key, f"file {p} does not exist")
    if p.is_dir() and key in _FILE_IN_DIRECTORY:
        candidate = p / _FILE_IN_DIRECTORY[key]
        if not candidate.exists():
            raise t.err(key, f"directory {p.resolve()} has no {_FILE_IN_DIRECTORY[key]}")
        p = candidate
    return str(p.resolve())


def _parse_stars(t, base_dir, gas):
    start = t.choice("start", BIRTH_MODELS.names(), default="gradual")
    model = BIRTH_MODELS[start]
    own = {p.name: p for p in model.options}
    t.check_unknown({"start", "mass_total", "n_stars", "imf", *FORMATION_KEYS, *own})
    for key in FORMATION_KEYS:  # the keys of other kinds of star formation
        if t.has(key) and key not in model.keys:
            takers = " or ".join(repr(n) for n in BIRTH_MODELS if key in BIRTH_MODELS[n].keys)
            raise t.err(key, f"is only used with start = {takers}")
    imf = t.choice("imf", ("kroupa", "equal"), default="kroupa")
    mass_total = t.number("mass_total", unit="Msun", minimum=0, strict=True)
    n_stars = t.integer("n_stars", minimum=1)
    births = t.path("births", base_dir)
    if births is not None and Path(births).is_dir():
        candidate = Path(births) / "births.ecsv"
        if not candidate.exists():
            raise t.err("births", f"directory {births} has no births.ecsv")
        births = str(candidate)
    births_masses = t.choice("births_masses", ("table", "kroupa", "equal"), default="table")
    births_phase = t.choice("births_phase_space", ("sampled", "table"), default="sampled")
    values = {
        "eta_r": t.number("eta_r", default=0.5, minimum=0, strict=True),
        "eta_sigma": t.number("eta_sigma", default=0.3, minimum=0),
        "kappa_sigma": t.number("kappa_sigma", default=1.8),
        "t_form_start": t.number("t_form_start", default=0.0, unit="Myr", minimum=0),
        "t_form_end": t.number("t_form_end", unit="Myr", minimum=0),
    }
    if births is not None:
        for key in ("mass_total", "n_stars", "imf", "t_form_start", "t_form_end"):
            if t.has(key):
                raise t.err(
                    key,
                    "cannot be combined with births (the table fixes the stars; "
                    "births_masses chooses their masses)",
                )
    else:
        for key in ("births_masses", "births_phase_space"):
            if t.has(key):
                raise t.err(key, "is only used together with births")
        if imf == "kroupa" and (mass_total is None) == (n_stars is None):
            raise ValueError(
                f"{t.where}: [stars] imf 'kroupa' needs exactly one of mass_total (Msun) "
                "and n_stars"
            )
        if imf == "equal" and n_stars is None:
            raise ValueError(f"{t.where}: [stars] imf 'equal' needs n_stars")
        if "t_form_end" in model.keys:
            end = values["t_form_end"] if values["t_form_end"] is not None else gas.t_ge
            if end is None:
                raise ValueError(
                    f"{t.where}: [stars] gradual formation needs t_form_end (Myr) or [gas] t_ge"
                )
            if end < values["t_form_start"]:
                raise t.err("t_form_end", f"({end}) must not precede t_form_start")
    try:  # the model's own keys, each checked by its declaration
        options = check_values(model.options, {k: v for k, v in t.d.items() if k in own})
    except ValueError as exc:
        raise ValueError(f"{t.where}: [stars] {exc}") from None
    return StarsConfig(
        start=start,
        mass_total=mass_total,
        n_stars=n_stars,
        imf=imf,
        births=births,
        births_masses=births_masses,
        births_phase_space=births_phase,
        options=options,
        **values,
    )


#: [run] keys of every run (the integrator's own keys come from its class)
_RUN_KEYS = tuple(f for f in RunSettings.__dataclass_fields__ if f != "options")


def _parse_run(t):
    integrator = t.choice("integrator", INTEGRATORS.names(), default=DEFAULT_INTEGRATOR)
    cls = INTEGRATORS[integrator]
    own = {p.name: p for p in cls.options}
    for key in t.d:
        others = [n for n in INTEGRATORS if n != integrator and key in _option_names(n)]
        if key not in own and key not in _RUN_KEYS and others:
            raise t.err(key, f"is an option of integrator {others[0]!r}, not of {integrator!r}")
    t.check_unknown({*_RUN_KEYS, *own})
    t.require("t_end", "end of the run, Myr")
    t.require("seed", "integer >= 0; fixes the realization")
    t_end = t.number("t_end", unit="Myr", minimum=0, strict=True)
    dt_output = t.power_of_two("dt_output", default=0.25)
    ratio = t_end / dt_output
    if ratio > MAX_OUTPUTS:
        raise t.err(
            "t_end",
            f"({t_end:g} Myr) is {ratio:.3g} outputs of dt_output = {dt_output:g} Myr; at most "
            f"{MAX_OUTPUTS:,} (a longer dt_output, or a shorter run)",
        )
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise t.err("t_end", f"({t_end} Myr) must be a multiple of dt_output ({dt_output} Myr)")
    dt_bridge = t.power_of_two("dt_bridge", default="auto", allow_auto=True)
    dt_min = t.power_of_two("dt_bridge_min", default=timesteps.DEFAULT_DT_MIN)
    dt_max = t.power_of_two("dt_bridge_max")
    if dt_bridge != "auto" and dt_bridge > dt_output:
        raise t.err("dt_bridge", f"({dt_bridge} Myr) must not exceed dt_output ({dt_output})")
    if dt_max is not None and dt_max > dt_output:
        raise t.err("dt_bridge_max", f"({dt_max} Myr) must not exceed dt_output ({dt_output})")
    if dt_min > (dt_max if dt_max is not None else dt_output):
        raise t.err("dt_bridge_min", f"({dt_min} Myr) exceeds the largest allowed Bridge step")
    try:  # the integrator's own keys, each checked by its declaration, then together
        options = check_values(cls.options, {k: v for k, v in t.d.items() if k in own})
        cls.check_options(options, dt_bridge=dt_bridge)
    except ValueError as exc:
        raise ValueError(f"{t.where}: [run] {exc}") from None
    return RunSettings(
        t_end=t_end,
        seed=t.integer("seed", minimum=0),
        integrator=integrator,
        dt_output=dt_output,
        dt_bridge=dt_bridge,
        eta_bridge=t.number("eta_bridge", default=timesteps.DEFAULT_ETA, minimum=0, strict=True),
        dt_bridge_min=dt_min,
        dt_bridge_max=dt_max,
        checkpoint_every=t.integer("checkpoint_every", default=8, minimum=1),
        channel=t.choice("channel", ("sockets", "mpi")),
        options=options,
    )


def _option_names(integrator):
    return {p.name for p in INTEGRATORS[integrator].options}
