"""``dcaf-extract run DIR -o OUTDIR``: gas and birth parameter tables from a snapshot series.

Writes benchmark.ecsv, gas_table.ecsv, retention.ecsv, births.ecsv and profiles.h5
into OUTDIR (docs/method.md section 1.6), with per-snapshot results cached in OUTDIR/.cache so an
interrupted run resumes where it stopped and gives identical tables.
"""

import logging
import sys
import warnings
from pathlib import Path

from dcaf_extract.cli.base import add_progress_argument, number
from dcaf_extract.cli.cluster_args import add_cluster_arguments, cluster_settings
from dcaf_extract.cli.commands.series_args import add_series_arguments, open_series

__all__ = ["add_parser", "main"]

log = logging.getLogger(__name__)


def _positive(kind):
    return number(kind, minimum=0, strict=True)


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    from dcaf_extract.analysis.retention import DEFAULT_FRACTIONS
    from dcaf_extract.analysis.shells import DEFAULT_N_SHELLS
    from dcaf_extract.fits.births import DEFAULT_DISPERSION_METHOD
    from dcaf_extract.models.gasmodel import DEFAULT_F_CAL

    p = subparsers.add_parser(name, help=help_text, description=__doc__.split("\n\n")[1])
    add_series_arguments(p)
    p.add_argument("-o", "--output", required=True, help="output directory (created)")
    p.add_argument(
        "--center",
        nargs="+",
        default=None,
        metavar="auto|domain|X Y Z",
        help="analysis centre: 'auto' finds the gas centre in every snapshot (a shrinking "
        "sphere), 'domain' takes the domain centre, X Y Z is a fixed point in pc "
        "(simulation frame) (default: auto)",
    )
    p.add_argument(
        "--region-radius",
        type=_positive(float),
        default=None,
        metavar="PC",
        help="analysis region radius in pc (default: largest 90%% stellar-mass radius)",
    )
    p.add_argument(
        "--total-radius",
        type=_positive(float),
        default=None,
        metavar="PC",
        help="count the cloud's gas mass at t0 inside this radius (default: all gas)",
    )
    p.add_argument(
        "--n-shells",
        type=_positive(int),
        default=DEFAULT_N_SHELLS,
        help=f"equal-volume shells in the region (default {DEFAULT_N_SHELLS})",
    )
    p.add_argument(
        "--fractions",
        nargs="+",
        type=float,
        default=list(DEFAULT_FRACTIONS),
        metavar="F",
        help="gas mass fractions of the retention shells (default %(default)s)",
    )
    p.add_argument(
        "--f-cal",
        type=float,
        default=DEFAULT_F_CAL,
        help=f"calibration shell fraction (default {DEFAULT_F_CAL})",
    )
    p.add_argument(
        "--dispersion-method",
        choices=("likelihood", "binned"),
        default=DEFAULT_DISPERSION_METHOD,
        help="birth dispersion-profile estimator (default: %(default)s)",
    )
    p.add_argument(
        "--workers",
        type=_positive(int),
        default=1,
        help="worker processes over snapshots, here (with --cluster local: the Dask "
        "LocalCluster's) (default: 1, serial)",
    )
    p.add_argument(
        "--max-memory",
        type=_memory,
        default="auto",
        metavar="BYTES",
        help="memory one worker may use on one snapshot (e.g. 4GiB, 512M): a snapshot "
        "larger than that, or of more than 2^20 elements, is read and analysed in chunks "
        "where its format can (STARFORGE and TORCH with h5py), with the same results to rounding; "
        "'none': read every snapshot whole (default: auto, half the available memory "
        "over the workers)",
    )
    add_cluster_arguments(p, what="snapshot task")
    _add_bootstrap_arguments(p)
    add_progress_argument(p)
    p.set_defaults(handler=main)
    return p


_non_negative_int = number(int, minimum=0)


def _memory(text):
    """``--max-memory``: "auto", "none" or an amount of memory (bytes)."""
    import argparse

    from dcaf_extract.pipeline.memory import parse_memory

    if text.strip().lower() in ("auto", "none"):
        return text.strip().lower()
    try:
        return parse_memory(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--max-memory ")) from None


def _add_bootstrap_arguments(p):
    from dcaf_extract.bootstrap import DEFAULT_RESAMPLES, DEFAULT_SEED, GAS_RESAMPLING

    g = p.add_argument_group(
        "uncertainties", "bootstrap intervals of every parameter (docs/method.md section 1.7)"
    )
    g.add_argument(
        "--bootstrap",
        type=_non_negative_int,
        default=DEFAULT_RESAMPLES,
        metavar="N",
        help="resamples of the bootstrap (gas elements, snapshots, stars); 0 = no intervals "
        f"(default: {DEFAULT_RESAMPLES}: the interval ends are stable to about 10%%)",
    )
    g.add_argument(
        "--bootstrap-seed",
        type=_non_negative_int,
        default=DEFAULT_SEED,
        metavar="SEED",
        help="seed of the resampling (default: %(default)s)",
    )
    g.add_argument(
        "--bootstrap-block",
        type=_non_negative_int,
        default=None,
        metavar="SNAPSHOTS",
        help="block length of the resampling of snapshots in time; 0 = snapshots are not "
        "resampled (default: the cube root of the number of snapshots after t0, rounded)",
    )
    g.add_argument(
        "--gas-resampling",
        choices=GAS_RESAMPLING,
        default="auto",
        help="gas elements drawn uniformly ('elements': SPH particles) or by mass ('mass': "
        "AMR cells); 'auto' chooses by the snapshot's kind (default: %(default)s)",
    )


def _interval_line(b):
    parts = []
    for key, unit in (("F_ret_max", ""), ("t_ge", " Myr"), ("t_exp", " Myr"), ("SFE", "")):
        lo, hi = b.get(f"{key}_lo"), b.get(f"{key}_hi")
        if lo is not None:
            parts.append(f"{key} in [{lo:.4g}, {hi:.4g}]{unit}")
    return "68% bootstrap intervals: " + ", ".join(parts) if parts else None


def parse_center(values):
    """``--center`` values -> "auto" (also for None), "domain" or a 3-tuple of floats (pc)."""
    if values is None:
        return "auto"
    if len(values) == 1 and values[0] in ("auto", "domain"):
        return values[0]
    if len(values) == 3:
        try:
            return tuple(float(v) for v in values)
        except ValueError:
            pass
    raise ValueError(f"--center takes 'auto', 'domain' or three numbers X Y Z (pc), got {values}")


def main(args):
    """Run the subcommand."""
    from dcaf_extract.analysis.region import CenterOffsetWarning
    from dcaf_extract.fits.quality import FitQualityWarning
    from dcaf_extract.pipeline import ExtractOptions, run_extraction

    center = parse_center(args.center)
    cluster = cluster_settings(args)
    if Path(args.output).exists() and not Path(args.output).is_dir():
        raise ValueError(f"-o {args.output}: is a file; give the directory to write the tables in")
    options = ExtractOptions(
        n_shells=args.n_shells,
        fractions=tuple(args.fractions),
        f_cal=args.f_cal,
        region_radius=args.region_radius,
        total_radius=args.total_radius,
        center=center,
        dispersion_method=args.dispersion_method,
        bootstrap=args.bootstrap,
        bootstrap_seed=args.bootstrap_seed,
        bootstrap_block=args.bootstrap_block,
        gas_resampling=args.gas_resampling,
    )
    series = open_series(args, center=options.center if isinstance(center, tuple) else None)
    for note in series.notes:  # what info says about the series, once, on stderr
        print(f"dcaf-extract run: note: {note}", file=sys.stderr)
    progress = not args.no_progress
    # every centre warning (not once per place in the code), each printed as it is given
    # by the CLI's one-line warnings, so that it also precedes an error it explains; and
    # every note on what the data do not support (docs/method.md section 1.9)
    with warnings.catch_warnings():
        warnings.simplefilter("always", CenterOffsetWarning)
        warnings.simplefilter("always", FitQualityWarning)
        result = run_extraction(
            series,
            args.output,
            options=options,
            workers=args.workers,
            cluster=cluster,
            progress=progress,
            max_memory=None if args.max_memory == "none" else args.max_memory,
            extra_meta={
                "directory": str(series.directory.resolve()),
                "command": "dcaf-extract run",
                "star_source": args.star_source,
            },
        )
    b = result.benchmark
    print(summary_line(len(series), series.code, b))
    line = _interval_line(b)
    if line:
        print(line)
    for path in result.files.values():
        print(path)
    return 0


def _value(b, name, unit=""):
    """``1.234 Myr``, with the parameter's flag where it is not "ok" (``nan [unconstrained]``)."""
    text = f"{b[name]:.4g}{unit}"
    flag = b.get(f"{name}_flag", "ok")
    return text if flag == "ok" else f"{text} [{flag}]"


def summary_line(n, code, b):
    """The one-line summary of an extraction; each time says its clock, each parameter the
    data do not fully support its flag (docs/method.md section 1.9)."""
    return (
        f"{n} snapshots ({code}), first star t0 = {b['t0_sim']:.4g} Myr (simulation clock); "
        f"R_pl0 = {_value(b, 'R_pl0', ' pc')}, M0 = {_value(b, 'M0', ' Msun')}, F_ret_max = "
        f"{_value(b, 'F_ret_max')}, t_ge - t0 = {_value(b, 't_ge', ' Myr')}, t_exp = "
        f"{_value(b, 't_exp', ' Myr')}, N_star = {b['N_star']}, SFE = {_value(b, 'SFE')}"
    )
