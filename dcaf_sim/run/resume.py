"""Whether a run file may be resumed with a config: same config, same input data.

A RUN.h5 stores the config it was made with (paths relative to the file) and
the SHA-256 of the data of every input file (:func:`input_digests`): the tables
its ``[gas]`` law reads (a tabulated law: the gas table, and the benchmark.ecsv
beside it whose fitted law continues the table) and ``[stars] births``.
:func:`check_resumable` refuses, naming every difference, a config or an input
that is not what the file was made with.

Files written before a key or value was renamed resume: the stored config is
read through :func:`upgrade_stored_config` first. An input digest the file does
not hold (an input that was not recorded when it was written) is not checked.
"""

import json
from pathlib import Path

from dcaf_sim.config import PATH_KEYS, paths
from dcaf_sim.gas.schema import upgrade_gas_table
from dcaf_sim.integrators.base import DEFAULT_INTEGRATOR, INTEGRATORS

__all__ = [
    "config_differences",
    "input_files",
    "input_digests",
    "check_resumable",
    "upgrade_stored_config",
]


def upgrade_stored_config(d):
    """A stored config dict as a config written today would hold it.

    ``[gas]``: the former names replaced (:func:`~dcaf_sim.gas.schema.upgrade_gas_table`).
    ``[run]``: files written before each integrator declared its own keys hold the
    keys of every integrator (those of the others had no effect: they are dropped)
    and leave out an integrator key whose default was taken (``softening``: it is
    filled in with that default, which is what the run used).
    """
    if not isinstance(d, dict):
        return d
    out = dict(d)
    if isinstance(out.get("gas"), dict):
        out["gas"] = upgrade_gas_table(out["gas"])
    run = out.get("run")
    if isinstance(run, dict) and run.get("integrator", DEFAULT_INTEGRATOR) in INTEGRATORS:
        name = run.get("integrator", DEFAULT_INTEGRATOR)
        own = {p.name: p for p in INTEGRATORS[name].options}
        foreign = {p.name for n in INTEGRATORS if n != name for p in INTEGRATORS[n].options}
        run = {k: v for k, v in run.items() if k in own or k not in foreign}
        for key, p in own.items():
            if key not in run and p.default is not None:
                run[key] = p.default
        out["run"] = run
    return out


def _flat(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update({(k, kk): vv for kk, vv in v.items()})
        else:
            out[(None, k)] = v
    return out


def _label(key):
    table, name = key
    return name if table is None else f"[{table}] {name}"


def config_differences(stored, wanted, *, base_dir):
    """The entries in which two config dicts differ: list of (label, stored, wanted).

    Paths (:data:`dcaf_sim.config.PATH_KEYS`) are compared as the files they name,
    relative ones against ``base_dir`` (the run file's directory), so a stored
    relative path and an absolute one to the same file agree. Missing entries are
    None.
    """
    a, b = _flat(stored), _flat(wanted)
    out = []
    for key in sorted(set(a) | set(b), key=lambda k: (k[0] or "", k[1])):
        x, y = a.get(key), b.get(key)
        if key in PATH_KEYS and isinstance(x, str) and isinstance(y, str):
            if paths.resolve(x, base_dir) == paths.resolve(y, base_dir):
                continue
        if x != y:
            out.append((_label(key), x, y))
    return out


def input_files(config):
    """The input files of a :class:`~dcaf_sim.config.RunConfig`: label -> path.

    Labels: ``[gas] <what>`` for the files of its law (:meth:`TimeLaw.input_files
    <dcaf_sim.gas.laws.TimeLaw.input_files>`), ``[stars] births``.
    """
    out = {f"[gas] {label}": path for label, path in config.gas.input_files().items()}
    if config.stars.births is not None:
        out["[stars] births"] = config.stars.births
    return out


def input_digests(config):
    """SHA-256 of the data of each input file of ``config``: {"[gas] table": hex, ...}.

    The digest covers column names, units and values, not the tables'
    provenance, so a table rewritten with the same data keeps its digest.
    """
    from dcaf_extract.tables import table_digest

    return {label: table_digest(path) for label, path in input_files(config).items()}


def _show(v):
    return "absent" if v is None else json.dumps(v)


def check_resumable(run_path, stored_config, stored_inputs, config):
    """ValueError unless ``config`` is the config a run file was made with.

    Names each entry that differs with both values, and each input file whose
    data changed since the run started (``stored_inputs``: :func:`input_digests`
    as stored; an empty dict skips that check).
    """
    run_path = Path(run_path)
    base = run_path.parent
    wanted = json.loads(json.dumps(config.to_dict(relative_to=base)))
    diffs = config_differences(upgrade_stored_config(stored_config), wanted, base_dir=base)
    problems = [f"{label} is {_show(x)} in the file, {_show(y)} now" for label, x, y in diffs]
    if not diffs and stored_inputs:
        now = input_digests(config)
        where = input_files(config)
        for label, digest in stored_inputs.items():
            if now.get(label) != digest:
                path = where.get(label)
                shown = _show(paths.relative_to(path, base) if path else None)
                problems.append(f"{label} ({shown}): its data changed")
    if problems:
        raise ValueError(
            f"{run_path} was made with a different config ({'; '.join(problems)}); rerun with the "
            "config and options it was made with to resume it, or delete it or choose "
            "another output path"
        )
