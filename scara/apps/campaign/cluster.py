"""The campaign's Dask cluster: a client started in a thread (:class:`_Cluster`), on a new
``distributed.LocalCluster`` of processes (one thread each, 127.0.0.1) or on an existing
scheduler whose address is checked first (:func:`check_scheduler`); the start, the
connection and the wait for a first worker are bounded (:func:`start_timeout`), and a
cluster is closed whatever happened. Each worker is set up as it joins by the plugin of
:mod:`scara.apps.campaign.workers`. The tasks go to the cluster a bounded window at a time,
their rows to the partial folder as they arrive (:func:`_compute`).
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import signal
import time
from typing import Any

from scara.apps.campaign.tasks import _short
from scara.apps.campaign.workers import (
    QUIET_WORKERS,
    _PrepareWorker,
    core_plan,
    deaf_to_interrupts,
    default_workers,
)
from scara.apps.campaign.worst import _call
from scara.core.errors import InputError, ScaraError
from scara.core.validate import describe

START_TIMEOUT = 120.0  # [s] for a cluster to start, a scheduler to answer and have a worker


def start_timeout() -> float:
    """[s] how long a cluster may take to start, and an existing scheduler to have a
    worker: ``SCARA_START_TIMEOUT`` if set, else :data:`START_TIMEOUT`.

    Raises:
        InputError: ``SCARA_START_TIMEOUT`` is not a number of seconds in (0, 86400].
    """
    text = os.environ.get("SCARA_START_TIMEOUT", "").strip()
    if not text:
        return START_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value <= 86400.0:
        raise InputError(
            f"SCARA_START_TIMEOUT must be a number of seconds in (0, 86400], got {text[:40]!r}"
        )
    return value


SCHEDULER_TIMEOUT = 20.0  # [s] to connect to an existing scheduler
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "ucxx")
"""The protocols a remote Dask scheduler may speak (those of distributed's comm backends,
less ``inproc``, which only reaches a scheduler in this process); :func:`schemes` keeps the
ones this installation can connect with."""


def schemes() -> tuple[str, ...]:
    """The protocols of :data:`SCHEMES` whose backend this installation of distributed
    registers and can make a connector of (its ``ucx`` is a stub without distributed-ucxx)."""
    try:
        from distributed.comm.registry import get_backend
    except Exception:  # distributed missing or broken: Client() says so
        return SCHEMES
    usable = []
    for scheme in SCHEMES:
        try:
            get_backend(scheme).get_connector()
        except Exception:  # not registered (ValueError), or a stub
            continue
        usable.append(scheme)
    return tuple(usable) or ("tcp",)


def check_scheduler(address: str | None) -> None:
    """A scheduler address is ``PROTOCOL://HOST:PORT`` (``tcp://10.0.0.5:8786``), PROTOCOL
    one of :func:`schemes` (tcp, tls, ws, wss; ucx with distributed-ucxx).

    Raises:
        InputError: it is not.
    """
    if address is None:
        return
    if not isinstance(address, str):
        raise InputError(
            f"--scheduler must be a Dask scheduler address PROTOCOL://HOST:PORT (a str) such "
            f"as tcp://127.0.0.1:8786, got {describe(address)}"
        )
    proto, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    port_ok = port.isascii() and port.isdigit() and 0 < int(port) < 65536
    host_ok = bool(host) and not any(c.isspace() or c in "/?#@" for c in host)
    if not (proto and host_ok and port_ok):
        raise InputError(
            f"--scheduler must be a Dask scheduler address PROTOCOL://HOST:PORT such as "
            f"tcp://127.0.0.1:8786, got {describe(address)}"
        )
    known = schemes()
    if proto not in known:
        raise InputError(
            f"--scheduler {address!r}: protocol {proto!r} is not one Dask reaches a scheduler "
            f"with here; use {', '.join(known)} (PROTOCOL://HOST:PORT such as "
            "tcp://127.0.0.1:8786)"
        )


class _Cluster:
    """A Dask client started in a thread (so that it starts while the references are
    computed): without ``scheduler`` on a new LocalCluster of ``workers`` processes (one
    thread each, 127.0.0.1, :data:`QUIET_WORKERS`), else on that scheduler; its workers
    import the toolkit at once. :meth:`close_soon` closes it in that thread (while the
    outputs are written); leaving the ``with`` block waits for that, and closes whatever is
    still open whatever happened. ``timeout`` [s] (default :data:`START_TIMEOUT`) bounds the
    start, and the wait for an existing scheduler's first worker."""

    def __init__(
        self, workers: int | None, scheduler: str | None, timeout: float | None = None
    ) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.timeout = START_TIMEOUT if timeout is None else float(timeout)
        self.made: list[Any] = []
        self.connected = math.inf  # time.monotonic() when the scheduler answered
        self.started = _in_thread(self._start)
        self.closing: Any = None
        self.hung = False  # the start did not end within the timeout

    def _start(self):
        from distributed import Client, LocalCluster

        plan = None
        if self.scheduler is None:
            import dask

            deaf_to_interrupts()  # the cluster's threads and worker processes: Ctrl-C is main's

            n = self.workers or default_workers()
            plan = core_plan(n)
            if plan is not None and plan[1]:
                # this thread's cores are inherited by the threads and processes it starts:
                # the cluster's scheduler, the Nanny and the workers (until each is pinned)
                os.sched_setaffinity(0, plan[1])
            with dask.config.set(QUIET_WORKERS):  # the workers take the config they start with
                self.made.append(LocalCluster(n_workers=n, threads_per_worker=1,
                                              processes=True, host="127.0.0.1",
                                              dashboard_address="127.0.0.1:0"))  # fmt: skip
            self.made.append(Client(self.made[0]))
        else:
            try:
                self.made.append(Client(self.scheduler, timeout=SCHEDULER_TIMEOUT))
                self.connected = time.monotonic()
            except OSError as exc:
                raise ScaraError(
                    f"cannot reach the Dask scheduler {self.scheduler}: {exc}; is it running "
                    "(dask scheduler), and is the address right?"
                ) from None
            except Exception as exc:  # a protocol it cannot use, a bad address, ...
                text = " ".join(str(exc).split())[:300]
                raise ScaraError(
                    f"cannot connect to the Dask scheduler --scheduler {self.scheduler}: "
                    f"{type(exc).__name__}: {text}"
                ) from None
        # each worker, also those joining later; the local ones pinned to a core each
        local = self.scheduler is None
        self.made[-1].register_plugin(_PrepareWorker(None if plan is None else plan[0], local))
        return self.made[-1]

    def client(self):
        """The client, once started (its start's error raised here, and a start that takes
        longer than the timeout: a scheduler that takes the connection and never answers),
        and on an existing scheduler once it has a worker (none within the timeout of the
        connection: an error naming the address)."""
        from concurrent.futures import TimeoutError as FutureTimeout

        try:
            client = self.started.result(timeout=self.timeout)
        except FutureTimeout:
            self.hung = True
            where = (
                "the local Dask cluster did not start"
                if self.scheduler is None
                else f"the Dask scheduler {self.scheduler} took the connection but did not answer"
            )
            raise ScaraError(f"{where} within {self.timeout:g} s") from None
        if self.scheduler is not None:
            left = self.timeout - (time.monotonic() - self.connected)
            try:
                client.wait_for_workers(1, timeout=max(left, 0.01))
            except TimeoutError:  # distributed's WorkerStartTimeoutError
                raise ScaraError(
                    f"the Dask scheduler {self.scheduler} has no workers: none joined within "
                    f"{self.timeout:g} s; start some (dask worker {self.scheduler} --nthreads "
                    "1), or set SCARA_START_TIMEOUT [s] to wait longer"
                ) from None
            except Exception as exc:  # the scheduler lost meanwhile
                raise ScaraError(
                    f"lost the Dask scheduler {self.scheduler} while waiting for a worker: "
                    f"{type(exc).__name__}: {_short(exc)[:300]}"
                ) from None
        return client

    def _close(self) -> None:
        while self.made:
            with contextlib.suppress(Exception):
                self.made.pop().close()

    def close_soon(self) -> None:
        started = self.started
        self.closing = _in_thread(lambda: (_wait(started, self.timeout), self._close()))

    def __enter__(self) -> _Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        # a start or a close under way ends first, within bounds: a start that hangs (a
        # scheduler that never answers) is left to its daemon thread
        _wait(self.started, 0.0 if self.hung else self.timeout)
        if self.closing is not None:
            _wait(self.closing, self.timeout)
        self._close()


def _in_thread(fn: Any) -> Any:
    """``fn()`` in a daemon thread, as a Future: unlike a ThreadPoolExecutor's thread, one
    that hangs does not hold up the end of the process."""
    import threading
    from concurrent.futures import Future

    future: Future = Future()

    def run() -> None:
        if future.set_running_or_notify_cancel():
            try:
                future.set_result(fn())
            except BaseException as exc:  # handed to whoever waits for the result
                future.set_exception(exc)

    threading.Thread(target=run, name="scara-cluster", daemon=True).start()
    return future


def _wait(future: Any, timeout: float) -> None:
    """Wait for ``future`` at most ``timeout`` seconds, whatever its outcome."""
    from concurrent.futures import wait

    wait([future], timeout=timeout)


def _compute(missing, partial, key, client, progress) -> None:
    """Run ``missing`` on ``client``'s cluster, a bounded window of tasks in flight (so that
    the client's memory does not grow with the campaign); each row goes to ``partial`` as it
    arrives, and the last ones when all are done."""
    from distributed import as_completed

    from scara.core.progress import bar as progress_bar

    # a tqdm bar on a terminal; in a log, a line at each tenth of the runs
    bar = progress_bar(len(missing), "campaign", "run", progress, lines=0.1, leave=False,
                       dynamic_ncols=True)  # fmt: skip
    try:
        pending = iter(missing)
        window = max(64, 4 * sum(client.nthreads().values()))  # tasks in flight at most
        first = [t for _, t in zip(range(window), pending)]
        running = as_completed(client.map(_call, first, campaign=key, pure=False))
        failed = 0
        for future in running:
            row = future.result()
            future.release()
            for task in itertools.islice(pending, 1):  # keep the window full
                running.add(client.submit(_call, task, campaign=key, pure=False))
            partial.add(row)
            _test_hook(partial)
            failed += row["status"] != "ok"
            if bar is not None:
                bar.set_postfix(failures=failed, refresh=False)
                bar.update()
        partial.flush()
    finally:
        if bar is not None:
            bar.close()


def _test_hook(partial) -> None:
    """Tests only: ``SCARA_TEST_KILL_AFTER_BATCHES=k`` kills this process with SIGKILL once
    ``k`` batch files are written."""
    k = os.environ.get("SCARA_TEST_KILL_AFTER_BATCHES")
    if k is not None and partial.count >= int(k):
        os.kill(os.getpid(), signal.SIGKILL)
