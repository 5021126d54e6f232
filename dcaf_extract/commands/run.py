"""``dcaf-extract run DIR -o OUTDIR``: gas and birth parameter tables from a snapshot series.

Writes benchmark.ecsv, gas_table.ecsv, retention.ecsv, births.ecsv and profiles.h5
into OUTDIR (SPEC 1.6), with per-snapshot results cached in OUTDIR/.cache so an
interrupted run resumes where it stopped and gives identical tables.
"""

import logging
import sys

__all__ = ["add_parser", "main"]

log = logging.getLogger(__name__)


def _positive(kind):
    def parse(text):
        value = kind(text)
        if not value > 0:
            raise ValueError(f"must be positive, got {text}")
        return value

    parse.__name__ = kind.__name__
    return parse


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    from ..births import DEFAULT_DISPERSION_METHOD
    from ..gasmodel import DEFAULT_F_CAL
    from ..retention import DEFAULT_FRACTIONS
    from ..shells import DEFAULT_N_SHELLS

    p = subparsers.add_parser(name, help=help_text, description=__doc__.split("\n\n")[1])
    p.add_argument("directory", help="directory of snapshots of one run")
    p.add_argument("-o", "--output", required=True, help="output directory (created)")
    p.add_argument(
        "--code",
        choices=("starforge", "torch", "yt"),
        default=None,
        help="snapshot format (default: detect STARFORGE or TORCH)",
    )
    p.add_argument(
        "--center",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        default=None,
        help="analysis centre in pc, simulation frame (default: the domain centre)",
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
        help="birth dispersion-profile estimator",
    )
    p.add_argument(
        "--star-source",
        choices=("particles", "amuse"),
        default="particles",
        help="TORCH: stars from the FLASH particle files or the stars*.amuse files",
    )
    p.add_argument(
        "--workers",
        type=_positive(int),
        default=1,
        help="Dask worker processes over snapshots (default 1: serial)",
    )
    p.add_argument(
        "--field-map",
        default=None,
        metavar="FIELDS.toml",
        help="with --code yt: which yt fields are the gas and the stars (FieldMap keys)",
    )
    p.add_argument("--index-dir", default=None, help="where yt caches its particle indices")
    p.add_argument(
        "--engine",
        choices=("yt", "h5py"),
        default="yt",
        help="read fields through yt (default) or straight from the HDF5 files (same "
        "arrays; several times faster on large snapshots)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=main)
    return p


def main(args):
    """Run the subcommand."""
    from ..formats.generic import load_field_map
    from ..pipeline import ExtractOptions, run_extraction
    from ..series import SnapshotSeries

    options = ExtractOptions(
        n_shells=args.n_shells,
        fractions=tuple(args.fractions),
        f_cal=args.f_cal,
        region_radius=args.region_radius,
        total_radius=args.total_radius,
        center=None if args.center is None else tuple(args.center),
        dispersion_method=args.dispersion_method,
    )
    field_map = load_field_map(args.field_map) if args.field_map else None
    series = SnapshotSeries.open(
        args.directory,
        code=args.code,
        center=options.center,
        star_source=args.star_source,
        field_map=field_map,
        index_dir=args.index_dir,
        engine=args.engine,
    )
    progress = not args.quiet and sys.stderr.isatty()
    result = run_extraction(
        series,
        args.output,
        options=options,
        workers=args.workers,
        progress=progress,
        extra_meta={
            "directory": str(series.directory.resolve()),
            "command": "dcaf-extract run",
            "star_source": args.star_source,
        },
    )
    b = result.benchmark
    print(
        f"{len(series)} snapshots ({series.code}), t0 = {b['t0_sim']:.4g} Myr: "
        f"R_pl0 = {b['R_pl0']:.4g} pc, M0 = {b['M0']:.4g} Msun, F_ret_max = "
        f"{b['F_ret_max']:.4g}, t_ge = {b['t_ge']:.4g} Myr, t_exp = {b['t_exp']:.4g} Myr, "
        f"N_star = {b['N_star']}, SFE = {b['SFE']:.4g}"
    )
    for path in result.files.values():
        print(path)
    return 0
