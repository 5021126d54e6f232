"""The cluster options both command lines share (``dcaf-extract run``, ``dcaf-sim
grid``): ``--cluster local|slurm|pbs|ADDRESS``, the batch-job options and
``--retries``, read into the keywords of
:func:`dcaf_extract.common.clusters.start_cluster`."""

from dcaf_extract.cli.base import given, refuse
from dcaf_extract.common.clusters import cluster_target

__all__ = ["BATCH_DEFAULTS", "add_cluster_arguments", "batch_settings", "cluster_settings"]

#: batch-cluster options (used with --cluster slurm|pbs only) and their defaults
BATCH_DEFAULTS = {
    "queue": None,
    "cores": 1,
    "memory": "2GB",
    "jobs": 1,
    "walltime": None,
    "account": None,
    "log_directory": None,
}


def add_cluster_arguments(p, *, what):
    """``--cluster``, the batch-job group and ``--retries`` on parser ``p``; ``what`` names
    one task in the help (e.g. "snapshot pass")."""
    p.add_argument(
        "--cluster",
        metavar="TARGET",
        help="run on Dask: local (a LocalCluster of --workers processes), slurm or pbs "
        "(batch jobs through dask-jobqueue), or the ADDRESS of a running scheduler "
        "(tcp://host:8786) (default: none)",
    )
    batch = p.add_argument_group("batch jobs (with --cluster slurm|pbs)")
    batch.add_argument("--queue", help="batch queue / partition (default: the system's)")
    batch.add_argument("--cores", type=int, help="cores per batch job (default: 1)")
    batch.add_argument("--memory", help="memory per batch job (default: 2GB)")
    batch.add_argument("--jobs", type=int, help="batch jobs to start (default: 1)")
    batch.add_argument(
        "--walltime", help="batch job walltime, e.g. 04:00:00 (default: the system's)"
    )
    batch.add_argument("--account", help="batch account / project (default: none)")
    batch.add_argument(
        "--log-directory",
        metavar="DIR",
        help="where the batch jobs write their logs (created; default: the directory the "
        "command runs in)",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=None,
        help=f"extra attempts of a failing {what} on Dask (default: 1)",
    )


def batch_settings(args):
    """The batch options given, with their defaults."""
    return {k: getattr(args, k) if getattr(args, k) is not None else v
            for k, v in BATCH_DEFAULTS.items()}  # fmt: skip


def cluster_settings(args, *, always_dask=False):
    """The :func:`~dcaf_extract.common.clusters.start_cluster` keywords (and ``retries``)
    of ``--cluster`` (and ``--scheduler``, ``--workers`` where the command has them);
    None when no cluster is named, unless ``always_dask`` (a command that always runs on
    Dask: then a LocalCluster of ``--workers``). Options that would change nothing are
    refused, naming them."""
    scheduler = getattr(args, "scheduler", None)
    if not args.cluster:
        refuse(args, list(BATCH_DEFAULTS), "only used with --cluster slurm|pbs")
        if scheduler:
            return {"scheduler": scheduler, "retries": _retries(args)}
        if always_dask:
            return {"workers": getattr(args, "workers", None), "retries": _retries(args)}
        refuse(args, ["retries"], "only used on Dask (--cluster)")
        return None
    kind, address = cluster_target(args.cluster)
    if kind in ("local", "address"):
        refuse(args, list(BATCH_DEFAULTS), "only used with --cluster slurm|pbs")
    if kind != "local" and given(args, "workers") and args.workers not in (None, 1):
        raise ValueError(
            f"--workers: not used with --cluster {args.cluster} (a batch cluster has --jobs "
            "jobs of --cores workers; a running scheduler has its own)"
        )
    if scheduler:
        raise ValueError("--scheduler: give a running scheduler once, as --cluster ADDRESS")
    if kind == "address":
        return {"scheduler": address, "retries": _retries(args)}
    if kind == "local":
        return {"workers": args.workers, "retries": _retries(args)}
    return {"cluster": kind, **batch_settings(args), "retries": _retries(args)}


def _retries(args):
    retries = 1 if args.retries is None else args.retries
    if retries < 0:
        raise ValueError(f"--retries must be >= 0, got {retries}")
    return retries
