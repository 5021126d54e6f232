"""The one place that prepares AMUSE: OpenMPI as root, the worker channel, citations.

Import this module (or call :func:`configure_amuse_environment`) before any
``amuse`` import that may start a worker. It never imports AMUSE itself at
import time.

- OpenMPI refuses to start as root unless ``OMPI_ALLOW_RUN_AS_ROOT`` and
  ``OMPI_ALLOW_RUN_AS_ROOT_CONFIRM`` are set; as root (CI, containers) they are
  set here, unless the user set them already.
- OpenMPI binds every worker it spawns to core 0 (its default binding policy
  for small jobs), so two realizations side by side on one node shared one
  core: ``OMPI_MCA_hwloc_base_binding_policy=none`` is set here (unless the
  user set it), which doubled the throughput of two runs on 2 cores.
- When a worker dies, ``mpiexec`` prints two boxes of help text ("Primary
  job terminated normally, but 1 process returned a non-zero exit code...")
  on top of D-CAF's one-line error: ``OMPI_MCA_orte_execute_quiet=1`` is set
  here (unless the user set it; ``=0`` brings them back for debugging MPI).
- The worker channel defaults to ``sockets``: the ``mpi`` channel busy-polls
  (about 25x the system CPU for the same wall time) and cannot spawn workers
  inside Dask worker processes. ``DCAF_AMUSE_CHANNEL=mpi`` overrides.
- AMUSE prints a citation notice when the interpreter exits; D-CAF silences
  it and offers the same references through :func:`citations`
  (``dcaf-sim cite``).
"""

import os

__all__ = [
    "DEFAULT_CHANNEL",
    "citations",
    "configure_amuse_environment",
    "silence_citation_banner",
    "worker_channel",
]

#: AMUSE channel used to talk to community-code workers unless overridden.
DEFAULT_CHANNEL = "sockets"

_ROOT_VARIABLES = ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM")


def configure_amuse_environment():
    """Set OpenMPI's variables for AMUSE workers (binding, root); idempotent.

    Only variables the user has not set are touched.
    """
    os.environ.setdefault("OMPI_MCA_hwloc_base_binding_policy", "none")
    os.environ.setdefault("OMPI_MCA_orte_execute_quiet", "1")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        for name in _ROOT_VARIABLES:
            os.environ.setdefault(name, "1")


def worker_channel():
    """The AMUSE ``channel_type`` for new workers: $DCAF_AMUSE_CHANNEL or sockets."""
    channel = os.environ.get("DCAF_AMUSE_CHANNEL", DEFAULT_CHANNEL)
    if channel not in ("sockets", "mpi"):
        raise ValueError(f"DCAF_AMUSE_CHANNEL must be 'sockets' or 'mpi', got {channel!r}")
    return channel


def silence_citation_banner():
    """Stop AMUSE from printing its citation notice at interpreter exit."""
    from amuse.support.literature import TrackLiteratureReferences

    TrackLiteratureReferences.suppress_output()


def citations(interface_modules):
    """The AMUSE literature references (text) of the community codes whose interfaces are
    in ``interface_modules`` (module names, e.g. those of every registered integrator:
    ``dcaf-sim cite``); a module that is not installed is left out. Nothing is started."""
    from amuse.support.literature import TrackLiteratureReferences

    code_classes = [
        cls for module in interface_modules if module and (cls := _interface_class(module))
    ]
    tracker = TrackLiteratureReferences.default()
    for cls in code_classes:
        tracker.register_class(cls)
    return tracker.all_literature_references_string()


def _interface_class(module_name):
    """The community-code interface class (the one with references) of a module, or None."""
    import importlib

    try:
        module = importlib.import_module(module_name)
    except ImportError:
        return None
    from amuse.support.literature import LiteratureReferencesMixIn

    for value in vars(module).values():
        if (
            isinstance(value, type)
            and value.__module__ == module_name
            and issubclass(value, LiteratureReferencesMixIn)
            and value.__name__.lower().endswith("interface")
        ):
            return value
    return None


configure_amuse_environment()
