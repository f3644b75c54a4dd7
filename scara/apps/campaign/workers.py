"""The campaign's Dask workers, as each is set up when it joins (:class:`_PrepareWorker`,
the worker plugin): the toolkit imported at once, the garbage-collector diagnosis removed,
and on a local cluster each worker pinned to a core of its own (:func:`core_plan`,
:func:`pin_worker`), deaf to a terminal's Ctrl-C from its start (:func:`deaf_to_interrupts`;
the client stops the cluster) and quiet while it closes. Also the settings the local
workers start with (:data:`QUIET_WORKERS`) and how many of them there may be
(:func:`default_workers`, :func:`max_workers`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal

QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "5s",
    # the Nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers: glibc then hands memory back
    # after nearly every free, and a run's short-lived arrays fault their pages in again
    # (measured: 6 times the page faults, a run about 1-5 % slower); None leaves it unset
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}
"""Dask settings of the local workers: a run is a Python loop that holds the GIL, and the
worker's own thread (its statistical profiler every 10 ms, its event-loop tick every 20 ms,
its monitors) takes the GIL from it: with Dask's defaults a run took 16-25 % longer in a
worker's task thread than in its main thread, with these about the same. Without the
Nanny's malloc setting, a run in a worker took 0-3 % longer than in a plain process timed at
the same moment (benchmarks/run.py measures the whole campaign). The dashboard's profile
page stays empty; workers use about 25 MB more memory."""


def default_workers() -> int:
    """The usable cores of this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


WORKERS_PER_CORE = 4
"""Local workers allowed per usable core (:func:`max_workers`): each is a process of its own
(a few hundred MB); beyond a few per core they only compete for the cores and the memory."""


def max_workers() -> int:
    """The most local workers a campaign starts: :data:`WORKERS_PER_CORE` per usable core,
    and at least 8."""
    return max(8, WORKERS_PER_CORE * default_workers())


def _prepare_worker() -> None:
    """In each worker as it joins: import what the runs need (the controllers' modules, and
    the campaign's tasks with the study's modules they import), and remove Dask's
    garbage-collector diagnosis, a Python callback on every collection (the runs make many
    short-lived objects; in one experiment runs were 6-7 % faster without it, though the
    whole campaign's overhead in benchmarks/run.py did not move measurably). Only Dask's log
    lines about long collections are lost."""
    from distributed.gc import disable_gc_diagnosis

    import scara.apps.campaign.tasks  # noqa: F401
    import scara.motion.control  # noqa: F401
    import scara.motion.simulation  # noqa: F401

    disable_gc_diagnosis(force=True)


PIN_LOCAL_WORKERS = True
"""Pin each worker of a local cluster to a core of its own when there are no more workers
than usable cores, and keep the cluster's own threads (scheduler, Nannies) on the cores
left over, if any (:func:`core_plan`); an external cluster's workers are left as they are.

Measured on the 2-core development machine, 6 rounds of 24 runs, 1 worker: unpinned, a run
took a median 10 % longer than in a plain process (5-17 %); with the worker on one core and
the rest on the other, 1 % less (-3 to +7 %). Why is not established: the unpinned worker
moved between the cores only 0-6 times in 8 runs (``nr_migrations``), too few by itself."""


def core_plan(workers: int) -> tuple[tuple[int, ...], set[int]] | None:
    """Where a local cluster of ``workers`` runs: (the core of each worker, the cores left for
    the cluster's own threads; empty: no core to spare, they go anywhere), the workers on the
    last usable cores (the first takes most interrupts); None: not pinned (more workers than
    cores, :data:`PIN_LOCAL_WORKERS` off, or no ``os.sched_getaffinity``)."""
    if not PIN_LOCAL_WORKERS or not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    if not 0 < workers <= len(cores):
        return None
    return tuple(cores[::-1][:workers]), set(cores[: len(cores) - workers])


def pin_worker(index: int, cores: tuple[int, ...]) -> int | None:
    """In the local worker ``index`` (its name): pin its threads, and so those it starts
    later, to ``cores[index]`` (:func:`core_plan`); returns that core (None: no such index).
    :func:`_unpinned` lets a thread use every core of the plan again."""
    global _UNPINNED
    if not 0 <= index < len(cores):
        return None
    _UNPINNED = set(os.sched_getaffinity(0)) | set(cores)
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(OSError):  # a thread that just ended
            os.sched_setaffinity(int(tid), {cores[index]})
    return cores[index]


_UNPINNED: set[int] | None = None  # in a pinned worker: the cores of the whole cluster


@contextlib.contextmanager
def _unpinned():
    """In a pinned worker: the calling thread (and the threads it starts) may use every core
    of the cluster inside the block (the campaign's end, when it saves its worst runs in
    threads: the other workers are idle then)."""
    if _UNPINNED is None:
        yield
        return
    mine = os.sched_getaffinity(0)
    os.sched_setaffinity(0, _UNPINNED)
    try:
        yield
    finally:
        os.sched_setaffinity(0, mine)


def _plugin_base() -> type:
    from distributed.diagnostics.plugin import WorkerPlugin

    return WorkerPlugin


class _PrepareWorker(_plugin_base()):  # type: ignore[misc]
    """The worker plugin that runs :func:`_prepare_worker` on each worker; on the workers of
    a local cluster (``local``) it pins each to its core of ``cores`` (:func:`pin_worker`;
    None: not) and keeps their log quiet while they close (:func:`_quiet_while_closing`)."""

    name = "scara-campaign-prepare"

    def __init__(self, cores: tuple[int, ...] | None = None, local: bool = False) -> None:
        self.cores, self.local = cores, local

    def setup(self, worker) -> None:
        _prepare_worker()
        if self.local:
            _ignore_interrupts()
            _quiet_while_closing(worker)
        if self.cores is not None and isinstance(worker.name, int):
            pin_worker(worker.name, self.cores)


def deaf_to_interrupts() -> None:
    """In a thread that starts a local cluster (not the main thread): SIGINT blocked in it,
    and so in the threads it starts (the cluster's event loop, the Nannies' threads that
    spawn the workers, also those that restart one later) and in the worker processes they
    spawn, from their first instruction (a blocked signal stays blocked across fork and
    exec). A terminal's Ctrl-C goes to the whole process group, the local workers too, and
    they are the client's to stop (it closes the cluster): a worker that took it while its
    interpreter starts printed "Fatal Python error: init_import_site" and a traceback, and
    later its own KeyboardInterrupt, under the campaign's one-line message. The kernel gives
    the signal to the main thread, whose handler raises the KeyboardInterrupt as before.
    CPython starts its multiprocessing resource tracker the same way, but unblocks SIGINT
    afterwards in the thread that started it (a Nanny's, on its first queue): it is started
    first, here, and the Nannies find it running. Not on a system without
    ``signal.pthread_sigmask``, nor in the main thread (Ctrl-C would no longer reach it)."""
    import threading

    if (
        hasattr(signal, "pthread_sigmask")
        and threading.current_thread() is not threading.main_thread()
    ):
        from multiprocessing import resource_tracker

        resource_tracker.ensure_running()
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _ignore_interrupts() -> None:
    """A local worker ignores SIGINT from now on (:func:`deaf_to_interrupts` keeps it blocked
    in the workers from their start; ignoring it also drops one that came meanwhile, and
    covers a system without signal masks once the worker has joined)."""
    with contextlib.suppress(ValueError):  # not the main thread: not a Nanny's worker
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _quiet_while_closing(worker) -> None:
    """Drop the log records of a local ``worker`` once it closes: a campaign interrupted or
    stopped by an error closes its cluster with runs under way, and each worker then logs the
    runs it cancels and the scheduler it has lost, under the campaign's own one-line message.
    Until then its warnings and errors are printed as Dask prints them."""
    from distributed.core import Status

    closing = {Status.closing, Status.closing_gracefully, Status.closed, Status.failed}

    def open_yet(record: logging.LogRecord) -> bool:
        return worker.status not in closing

    for handler in logging.getLogger("distributed").handlers:
        handler.addFilter(open_yet)
