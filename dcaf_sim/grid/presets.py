"""The built-in grids (``dcaf-sim grid --preset NAME``): the one list of them.

Each preset is a grid-file dictionary (:func:`dcaf_sim.grid.grid_from_dict`); the
``--preset`` choices and :func:`dcaf_sim.grid.preset` read this registry, so a new
preset is one entry here (or :meth:`PRESETS.register
<dcaf_sim.registry.Registry.register>` at run time).
"""

from dcaf_sim.registry import Registry

__all__ = ["PRESETS"]

#: grid presets: name -> grid-file dict
PRESETS = Registry(
    "grid preset",
    {
        # Paper Table 2 (docs/method.md section 2.4): 4 SFE x 3 F_ret,max x 3 t_exp/t_ff x 4 t_ff
        # = 144 models; each to the later of 25 Myr and t_ge + 2 t_ff (30 Myr for t_ff = 10 Myr).
        "paper-table2": {
            "name": "paper-table2",
            "realizations": 10,
            "seed": 0,
            "defaults": {
                "M_star": 1000.0,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "t_end": "auto",
            },
            "product": {
                "SFE": [0.05, 0.15, 0.3, 0.5],
                "F_ret_max": [1.5, 2.5, 4.0],
                "t_exp_over_tff": [0.1, 0.5, 1.0],
                "t_ff": [0.5, 1.0, 3.0, 10.0],
            },
        },
        # Reduced (the demo and CI smoke test): 8 models (SFE, F_ret,max and t_exp/t_ff at their
        # extremes, t_ff = 1 Myr), 2 realizations, M_* = 200 Msun (~400 stars), to 8 Myr
        # (t_ge + 7 t_ff, past the bound fraction's t_ge + 2 t_ff): 16 runs, about a minute on
        # 2 cores (docs/benchmarks.md).
        "paper-demo": {
            "name": "paper-demo",
            "realizations": 2,
            "seed": 0,
            "defaults": {
                "M_star": 200.0,
                "t_ge_over_tff": 1.0,
                "eta_sigma": 0.3,
                "eta_r": 0.5,
                "kappa_sigma": 1.8,
                "t_end": 8.0,
            },
            "product": {
                "SFE": [0.15, 0.5],
                "F_ret_max": [1.5, 4.0],
                "t_exp_over_tff": [0.1, 1.0],
                "t_ff": [1.0],
            },
        },
    },
)
