"""Synthetic grid driver for the kill-and-resume test: grid_driver.py OUTDIR LOG SECONDS."""

import sys

from dcaf_sim import grid
from dcaf_sim.grid import engine


def synthetic_grid(log, seconds, *, realizations=3, fail_attempts=0):
    """4 models x ``realizations`` of the synthetic task, logging to ``log``."""
    return grid.grid_from_dict(
        {
            "name": "synthetic",
            "realizations": realizations,
            "defaults": {
                "M_star": 100.0,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "F_ret_max": 2.5,
                "t_ff": 1.0,
                "t_end": 3.0,
            },
            "product": {"SFE": [0.1, 0.2], "t_exp_over_tff": [0.1, 1.0]},
            "config": {
                "synthetic": {"seconds": seconds, "log": str(log), "fail_attempts": fail_attempts}
            },
        }
    )


if __name__ == "__main__":
    outdir, log, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    client, close = engine.start_cluster(workers=2)
    try:
        engine.run_grid(
            synthetic_grid(log, seconds),
            outdir,
            client=client,
            task_function=engine.synthetic_task,
            analyze=engine.synthetic_analyze,
            progress=False,
        )
    finally:
        close()
