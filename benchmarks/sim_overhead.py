"""Overhead of a D-CAF run against a bare integrator ``evolve_model``, in one run.

Same stars, same span in every case (the set-up of docs/method.md section
2.3.3): N Kroupa stars, an isolated virialised Plummer sphere of virial radius
1 pc, written to a births.ecsv with t_birth = 0 so that every case starts
from exactly these stars. Cases, each in a fresh subprocess; CPU = the subprocess itself plus its
descendants (mpiexec or orted and the ph4 worker), sampled from /proc every
50 ms while they live (Linux):

- ``bare``: ph4 (same converter and settings as D-CAF) ``evolve_model(t_end)``,
  one call;
- ``dcaf-nogas``: ``run_model`` on the same stars without gas (M0 = 0):
  steps, outputs, energy budget, checkpoints, but no kicks: the framework's
  own overhead;
- ``dcaf``: ``run_model`` with a static Plummer gas partner (M_gas from
  ``--sfe``, default SFE 0.5, same scale radius), Bridge step from the "auto"
  rule: the full cost, kicks included (each kick makes ph4 recommit).

Each case with the ``sockets`` and the ``mpi`` channel. Prints a markdown
table; ``--write-docs`` puts it into docs/benchmarks.md under the heading
"dcaf-sim runner" (only that section is replaced).

Usage::

    .venv/bin/python benchmarks/sim_overhead.py [--n 1000] [--t-end 1] [--write-docs]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADING = "## dcaf-sim runner"

CHILD = r"""
import json, os, resource, sys, threading, time
cfg_dict, case, out = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]

# CPU of the AMUSE workers (descendants: mpiexec/orted, the worker): sampled from
# /proc while they live, since they are not reaped into RUSAGE_CHILDREN
_seen, _stop = {}, threading.Event()
def _sample():
    tick = os.sysconf("SC_CLK_TCK")
    while not _stop.is_set():
        procs = {}
        for d in os.listdir("/proc"):
            if d.isdigit():
                try:
                    st = open(f"/proc/{d}/stat").read()
                except OSError:
                    continue
                rest = st[st.rindex(")") + 2:].split()
                procs[int(d)] = (int(rest[1]), int(rest[11]) / tick, int(rest[12]) / tick)
        tree, frontier = set(), [os.getpid()]
        while frontier:
            parent = frontier.pop()
            for pid, (ppid, _, _) in procs.items():
                if ppid == parent and pid not in tree:
                    tree.add(pid)
                    frontier.append(pid)
        for pid in tree:
            u, s = procs[pid][1:]
            pu, ps = _seen.get(pid, (0.0, 0.0))
            _seen[pid] = (max(u, pu), max(s, ps))
        time.sleep(0.05)
threading.Thread(target=_sample, daemon=True).start()

from dcaf_sim.amuse_env import silence_citation_banner
from dcaf_sim.config import RunConfig
from dcaf_sim.run import make_background, make_birth_plan, run_model
silence_citation_banner()
cfg = RunConfig.from_dict(cfg_dict)
result = {}
if case == "bare":
    from dcaf_sim.integrators import make_integrator
    bg = make_background(cfg.gas)
    plan = make_birth_plan(cfg, bg)  # the births table: the same stars as the D-CAF cases
    t0 = time.perf_counter()
    with make_integrator("ph4", mass_scale=plan.total_mass + float(bg.mass(0.0)),
                         softening=cfg.run.softening_pc,
                         initial_timestep_fac=cfg.run.initial_timestep_fac) as code:
        code.add_stars(plan.id, plan.mass, plan.position, plan.velocity)
        e0 = code.kinetic_energy() + code.potential_energy()
        code.evolve(cfg.run.t_end)
        e1 = code.kinetic_energy() + code.potential_energy()
        result["steps"] = code.step_count()
    result["energy_error"] = abs(e1 / e0 - 1.0)
    result["n"] = len(plan)
else:
    from dcaf_sim.run.runfile import read_run
    t0 = time.perf_counter()
    run_model(cfg, out)
    data = read_run(out)
    result["energy_error"] = float(abs(data.energy["total_error"]).max())
    result["n"] = int(len(data.snapshot(-1)["id"]))
    result["dt_bridge"] = sorted({float(x) for x in data.steps["dt_bridge"]})
    result["steps"] = int(data.attrs.get("nbody_steps", 0))
result["wall"] = time.perf_counter() - t0
time.sleep(0.1)
_stop.set()
me = resource.getrusage(resource.RUSAGE_SELF)
result["user"] = me.ru_utime + sum(u for u, _ in _seen.values())
result["sys"] = me.ru_stime + sum(s for _, s in _seen.values())
print("RESULT " + json.dumps(result))
"""


def _config(births, t_end, m_gas, seed):
    return {
        "gas": {"model": "static", "M0": m_gas, "R_pl0": 0.589},  # as the stars' Plummer
        "stars": {"births": births, "births_masses": "table", "births_phase_space": "table"},
        "run": {"t_end": t_end, "dt_output": 0.25, "seed": seed, "checkpoint_every": 8},
    }


def _write_stars(path, n, seed):
    """N Kroupa stars, an isolated virialised Plummer of virial radius 1 pc, born at t = 0."""
    import numpy as np

    from dcaf_extract import tables
    from dcaf_sim import formation

    plan = formation.virial(
        n_stars=n, imf="kroupa", gas_mass=0.0, gas_scale_radius=0.589, rng=seed
    )
    zeros = np.zeros(len(plan))
    tables.write_births(
        path,
        id=plan.id,
        t_birth=zeros,
        t_first=zeros,
        mass=plan.mass,
        position=plan.position,
        velocity=plan.velocity,
        provenance=tables.make_provenance(inputs=[], options={"n": n, "seed": seed}),
    )
    return plan.total_mass


def _measure(cfg, case, channel, workdir, name):
    env = dict(os.environ, DCAF_AMUSE_CHANNEL=channel)
    out = Path(workdir) / f"{name}-{channel}.h5"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(cfg), case, str(out)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    wall_total = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{case}/{channel} failed:\n{proc.stderr[-3000:]}")
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    result = json.loads(line[len("RESULT ") :])
    result["wall_process"] = wall_total
    return result


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1000, help="number of stars (Kroupa)")
    p.add_argument("--t-end", type=float, default=1.0, help="span, Myr")
    p.add_argument("--sfe", type=float, default=0.5, help="M_star / (M_star + M_gas)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--channels", default="sockets,mpi")
    p.add_argument(
        "--fixed-steps",
        default="0.0625,0.00390625",
        help="extra `dcaf` cases with these fixed Bridge steps (Myr), first channel only",
    )
    p.add_argument("--write-docs", action="store_true")
    args = p.parse_args(argv)

    rows = []
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        births = str(Path(tmp) / "births.ecsv")
        m_star = _write_stars(births, args.n, args.seed)
        m_gas = m_star * (1.0 - args.sfe) / args.sfe
        cases = {
            "bare": _config(births, args.t_end, 0.0, args.seed),
            "dcaf-nogas": _config(births, args.t_end, 0.0, args.seed),
            "dcaf": _config(births, args.t_end, m_gas, args.seed),
        }
        for i, channel in enumerate(args.channels.split(",")):
            todo = dict(cases)
            if i == 0 and args.fixed_steps:
                for dt in args.fixed_steps.split(","):
                    cfg = _config(births, args.t_end, m_gas, args.seed)
                    cfg["run"]["dt_bridge"] = float(dt)
                    todo[f"dcaf, fixed step 1/{round(1 / float(dt))}"] = cfg
            res = {
                case: _measure(cfg, "bare" if case == "bare" else "dcaf", channel, tmp, f"c{j}")
                for j, (case, cfg) in enumerate(todo.items())
            }
            for case, r in res.items():
                cpu = (r["user"] + r["sys"]) / (res["bare"]["user"] + res["bare"]["sys"])
                per_step = cpu * res["bare"]["steps"] / r["steps"]
                rows.append((channel, case, r, r["wall"] / res["bare"]["wall"], cpu, per_step))
    lines = [
        f"The same N = {args.n} Kroupa stars in every case (seed {args.seed}, {m_star:.0f} Msun, "
        f"an isolated virialised Plummer of virial radius 1 pc); `dcaf` adds a static Plummer "
        f"gas of {m_gas:.0f} Msun (SFE {args.sfe}) with the same scale radius 0.589 pc as a "
        f"Bridge partner; {args.t_end:g} Myr, ph4 (1-Myr converter, initial_timestep_fac 0.25, "
        f"softening 0.005 pc), outputs every 0.25 Myr. Load average at start {load:.1f} on "
        f"{os.cpu_count()} cores. Command: `.venv/bin/python benchmarks/sim_overhead.py "
        f"--n {args.n} --t-end {args.t_end:g}`.",
        "",
        "| channel | case | Bridge step (Myr) | wall (s) | wall / bare | user CPU (s) | "
        "system CPU (s) | CPU / bare | ph4 steps | CPU per step / bare | max energy error |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for channel, case, r, ratio, cpu, per_step in rows:
        dt = ", ".join(f"1/{round(1 / x)}" for x in r.get("dt_bridge", [])) or "-"
        lines.append(
            f"| {channel} | {case} | {dt} | {r['wall']:.2f} | {ratio:.2f}x | {r['user']:.2f} | "
            f"{r['sys']:.2f} | {cpu:.2f}x | {r['steps']} | {per_step:.2f}x | "
            f"{r['energy_error']:.1e} |"
        )
    bare = next(r for ch, case, r, *_ in rows if case == "bare")
    full = next(row for row in rows if row[1] == "dcaf")
    lines += [
        "",
        f"Reading it: the framework itself (`dcaf-nogas`: stepping, outputs, energy budget, "
        f"checkpoint) costs {rows[1][4]:.2f}x the bare CPU. With the gas (`dcaf`, "
        f"{full[4]:.2f}x CPU with {full[0]}), ph4 takes {full[2]['steps'] / bare['steps']:.2f}x "
        f"the steps of the bare run because the same stars sit in a potential twice as deep "
        f"(physics, not overhead), and each step costs {full[5]:.2f}x: the kicks, each of which "
        f"makes ph4 recommit (all forces again, all timesteps reset to initial_timestep_fac of "
        f"their natural value; docs/method.md section 2.3.3). The fixed-step rows show how "
        f"that part scales with "
        f"the number of kicks: the Bridge step is the lever, and the step rule "
        f"(dcaf_sim.timesteps) chooses the largest one the convergence test accepts.",
    ]
    table = "\n".join(lines)
    print(table)
    if args.write_docs:
        _write_docs(table)
    return 0


SUBHEADING = "### Overhead against a bare evolve_model"


def write_subsection(subheading, body):
    """Replace (or add) ``subheading`` inside the runner's section of docs/benchmarks.md.

    The other ``## `` sections of that file are written by other benchmarks: only the text
    between ``subheading`` and the next ``### `` or ``## `` heading changes.
    """
    path = ROOT / "docs" / "benchmarks.md"
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    if HEADING not in text:
        text = text.rstrip("\n") + f"\n\n{HEADING}\n"
    sec_start = text.index(HEADING)
    sec_end = text.find("\n## ", sec_start + len(HEADING))
    sec_end = len(text) if sec_end < 0 else sec_end + 1
    section = text[sec_start:sec_end]
    block = f"{subheading}\n\n{body.strip()}\n\n"
    i = section.find(subheading)
    if i < 0:
        section = section.rstrip("\n") + "\n\n" + block
    else:
        j = min(
            (k for k in (section.find("\n### ", i + 1), section.find("\n## ", i + 1)) if k >= 0),
            default=len(section),
        )
        section = section[:i] + block + section[j:].lstrip("\n")
    rest = text[sec_end:].lstrip("\n")
    text = text[:sec_start] + section.rstrip("\n") + "\n" + ("\n" + rest if rest else "")
    path.write_text(text.rstrip("\n") + "\n")


def _write_docs(table):
    write_subsection(SUBHEADING, table)


if __name__ == "__main__":
    sys.exit(main())
