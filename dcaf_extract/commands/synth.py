"""``dcaf-extract synth OUTDIR``: write a synthetic STARFORGE or TORCH snapshot series.

Defaults give a benchmark-like run: a two-phase Plummer gas cloud (M0 = 1.4e4 Msun,
R_pl0 = 5 pc, F_ret_max = 2.2, t_ge - t0 = 4 Myr, t_exp = 2 Myr) forming 1000 Msun of
Kroupa stars (eta_r = 0.5, eta_sigma = 0.3, kappa_sigma = 1.8) at a constant rate from
t0 = 1 Myr to t_ge, with one snapshot before the first star. Times are on the simulation
clock (Myr).
"""

import logging

__all__ = ["add_parser", "main"]

log = logging.getLogger(__name__)


def add_parser(subparsers, name, help_text):
    """Register the subcommand."""
    p = subparsers.add_parser(name, help=help_text, description=__doc__.split("\n\n")[1])
    p.add_argument("outdir", help="output directory (must be empty or absent)")
    p.add_argument(
        "--layout", choices=("starforge", "starforge-multi", "torch"), default="starforge"
    )
    p.add_argument("--n-gas", type=int, default=100_000, help="STARFORGE gas particles")
    p.add_argument("--n-snapshots", type=int, default=8, help="number of snapshots")
    p.add_argument("--n-before", type=int, default=1, help="snapshots before t0")
    p.add_argument("--n-files", type=int, default=4, help="files per snapshot (multi-file)")
    p.add_argument("--seed", type=int, default=0)
    g = p.add_argument_group("gas (two-phase Plummer model, SPEC 1.4)")
    g.add_argument("--M0", type=float, default=1.4e4, help="gas Plummer mass at t0, Msun")
    g.add_argument("--R-pl0", type=float, default=5.0, help="Plummer radius at t0, pc")
    g.add_argument("--t0", type=float, default=1.0, help="first star, Myr (simulation clock)")
    g.add_argument("--t-ge", type=float, default=5.0, help="gas expulsion starts, Myr")
    g.add_argument("--t-exp", type=float, default=2.0, help="expansion e-folding time, Myr")
    g.add_argument("--F-ret-max", type=float, default=2.2, help="peak retention at f_cal")
    g.add_argument("--static", action="store_true", help="static Plummer gas instead")
    s = p.add_argument_group("stars (SPEC 2.2)")
    s.add_argument("--M-star", type=float, default=1000.0, help="stellar mass, Msun")
    s.add_argument("--n-stars", type=int, default=None, help="equal-mass stars instead of IMF")
    s.add_argument("--eta-r", type=float, default=0.5)
    s.add_argument("--eta-sigma", type=float, default=0.3)
    s.add_argument("--kappa-sigma", type=float, default=1.8)
    p.add_argument(
        "--t-end", type=float, default=None, help="last snapshot, Myr (default t_ge + 2 t_exp)"
    )
    p.add_argument("--double", action="store_true", help="STARFORGE: double-precision fields")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty outdir")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.set_defaults(handler=main)
    return p


def main(args):
    """Run the subcommand."""
    from ..gasmodel import TwoPhaseGasModel
    from ..synthetic import StarFormation, StaticPlummerGas, default_times, write_series

    if args.static:
        gas = StaticPlummerGas(M0=args.M0, R_pl0=args.R_pl0, t0=args.t0, t_ge=args.t_ge)
    else:
        gas = TwoPhaseGasModel(
            M0=args.M0,
            R_pl0=args.R_pl0,
            t_ge=args.t_ge,
            F_ret_max=args.F_ret_max,
            t_exp=args.t_exp,
            t0=args.t0,
        )
    stars = StarFormation(
        M_star=args.M_star,
        n_stars=args.n_stars,
        eta_r=args.eta_r,
        eta_sigma=args.eta_sigma,
        kappa_sigma=args.kappa_sigma,
    )
    t_end = args.t_end if args.t_end is not None else args.t_ge + 2.0 * args.t_exp
    times = default_times(gas, args.n_snapshots, t_end=t_end, n_before=args.n_before)
    series = write_series(
        args.outdir,
        layout=args.layout,
        gas=gas,
        stars=stars,
        times_myr=times,
        seed=args.seed,
        n_gas=args.n_gas,
        n_files=args.n_files,
        double=args.double,
        overwrite=args.overwrite,
        progress=args.progress,
    )
    print(
        f"wrote {len(series.paths)} {args.layout} snapshots ({series.births.n} stars, "
        f"t0 = {series.t0_myr:.4g} Myr) to {series.directory}"
    )
    return 0
