"""Kill the N-body worker of a running realization (a test helper, importable by Dask workers).

:func:`install` wraps :meth:`dcaf_sim.run.model._Run.output` so that, once output
number ``after_output`` is written into the run's memory, the code's worker
binary gets SIGKILL, as a crash or an out-of-memory kill would. With
``once_flag`` (a path) it kills only while that file does not exist, and
creates it: the retry then runs undisturbed.
"""

import os
import signal
import time
from pathlib import Path

__all__ = ["install", "kill_worker", "killing_task"]


def kill_worker(integrator, timeout=30.0):
    """SIGKILL the worker binary of ``integrator`` and wait until its mpiexec is gone."""
    pids = integrator.worker_pids()  # mpiexec first, then the worker it started
    assert len(pids) >= 2, f"expected mpiexec and a worker, got {pids}"
    for pid in pids[1:]:
        os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + timeout
    while integrator.worker_alive() is not False:
        if time.monotonic() > deadline:
            raise TimeoutError("the killed worker's mpiexec did not exit")
        time.sleep(0.05)


def install(after_output, once_flag=None):
    """Make every run of this process kill its worker after output ``after_output``."""
    from dcaf_sim.run import model as run

    original = run._Run.output
    if getattr(original, "_kills_after", None) is not None:
        original = original._original

    def output(self, index, t):
        result = original(self, index, t)
        if index == after_output and self.integrator is not None:
            if once_flag is None or not Path(once_flag).exists():
                if once_flag is not None:
                    Path(once_flag).write_text(f"killed after output {index}\n")
                kill_worker(self.integrator)
        return result

    output._kills_after = after_output
    output._original = original
    run._Run.output = output


def killing_task(config, output_path, *, after_output):
    """A grid task function: the default one, whose first attempt loses its worker."""
    from dcaf_sim.grid import engine

    install(after_output, Path(output_path).with_suffix(".killed"))
    return engine.run_realization(config, output_path)
