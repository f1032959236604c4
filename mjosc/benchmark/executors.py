"""Where a sweep's chunks run: local worker processes (the default) or Ray tasks.

An executor takes a function and a list of argument tuples and yields
``(index, result)`` pairs as the chunks finish, in completion order.  The
sweep writes each result the moment it arrives, so the order does not matter
for the table (it is sorted at the end) and an interruption loses only the
chunks still running.  :meth:`close` ends every worker it started.

* ``LocalExecutor``: ``multiprocessing`` processes with the ``spawn`` context
  (no MuJoCo or OpenGL state is inherited from the parent).  Workers ignore
  SIGINT, so Ctrl-C reaches only the parent, which then terminates them.
  One worker means: in this process.
* ``RayExecutor``: ``ray.remote`` tasks (optional extra ``mjosc[ray]``);
  ``ray.init()`` starts a local Ray bound to 127.0.0.1, or ``address``
  connects to a running cluster.
"""

from __future__ import annotations

import multiprocessing
import os
import signal

from mjosc.errors import MjoscError

EXECUTORS = ("local", "ray")


def _ignore_sigint() -> None:
    # The parent owns Ctrl-C: it saves what has finished and then terminates the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def stop_resource_tracker() -> None:
    """End multiprocessing's resource tracker now instead of when this process exits.

    Call it once the pools are gone and nothing refers to them (clear the frames of a traceback
    that held one): their semaphores unregister as they are collected, so the tracker stops
    without reporting them as leaked.
    """
    import gc
    from multiprocessing import resource_tracker

    gc.collect()
    stop = getattr(resource_tracker._resource_tracker, "_stop", None)  # present in Python >= 3.11
    if stop is not None:
        stop()


def _call(packed):
    function, index, arguments = packed
    return index, function(*arguments)


class LocalExecutor:
    """Chunks in ``workers`` spawned processes; ``workers=1`` runs them in this process
    (no interpreter start-up: for small sweeps, tests and debugging)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self._pool = None

    def run(self, function, argument_list):
        jobs = [(function, index, tuple(arguments)) for index, arguments in enumerate(argument_list)]
        if not jobs:
            return
        if self.workers == 1:
            for job in jobs:
                yield _call(job)
            return
        context = multiprocessing.get_context("spawn")
        self._pool = context.Pool(min(self.workers, len(jobs)), initializer=_ignore_sigint)
        yield from self._pool.imap_unordered(_call, jobs)
        self._pool.close()
        self._pool.join()
        self._pool = None

    def close(self) -> None:
        """End the worker processes now (after an interruption: their chunks are lost)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None


class RayExecutor:
    """Chunks as Ray tasks, one CPU each.

    Without ``address`` a private local Ray is started with ``workers`` CPUs,
    bound to 127.0.0.1 and without the dashboard; with ``address`` (e.g.
    ``"ray://head:10001"`` or ``"auto"``) the tasks go to that cluster, whose
    workers need the same mjosc installed.
    """

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise MjoscError("--executor ray needs Ray: pip install 'mjosc[ray]' (or use --executor local)") from None
        self._ray = ray
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.address = address
        self._pending = []
        self._started = False

    def _init(self) -> None:
        ray = self._ray
        if ray.is_initialized():
            return
        if self.address:
            ray.init(address=self.address, logging_level="ERROR", log_to_driver=False)
        else:
            ray.init(num_cpus=self.workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                     logging_level="ERROR", log_to_driver=False)
        self._started = True

    def run(self, function, argument_list):
        ray = self._ray
        self._init()
        task = ray.remote(num_cpus=1, max_retries=0)(_call)
        refs = {task.remote((function, index, tuple(arguments))): index
                for index, arguments in enumerate(argument_list)}
        self._pending = list(refs)
        while self._pending:
            done, self._pending = ray.wait(self._pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)

    def close(self) -> None:
        """Cancel the unfinished tasks and stop the Ray this executor started."""
        ray = self._ray
        for ref in self._pending:
            ray.cancel(ref, force=True)
        self._pending = []
        if self._started and ray.is_initialized():
            ray.shutdown()
        self._started = False


def make_executor(name: str, *, workers: int | None = None, address: str | None = None):
    """``"local"`` (default, nothing to install) or ``"ray"``; ``address`` is Ray's only."""
    if name not in EXECUTORS:
        raise MjoscError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
    if name == "local":
        if address:
            raise MjoscError("--address is for --executor ray; drop it for the local executor")
        return LocalExecutor(workers)
    return RayExecutor(workers, address)
