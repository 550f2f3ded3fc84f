"""Distribution of a parameter plane's blocks over a dask.distributed cluster.

Blocks are tasks (:func:`gearsim.compute.cells.compute_block`, the only harness code the
workers run): on an embedded ``LocalCluster`` of this machine's cores (one process with one
thread each) or an existing cluster (``scheduler="tcp://host:port"``). The scheduler and the
workers of an existing cluster must import ``gearsim`` (the scheduler unpickles the tasks'
arguments too): start them from the repository's environment, ``.venv/bin/dask scheduler`` and
``.venv/bin/dask worker ADDR``, where the package is installed; otherwise every block fails with
"Error during deserialization of the task graph". The FMU itself is sent to them. dask is
imported when a cluster is used, not before.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import sys
import time
from typing import Any

from .compute.cells import compute_block, failed_block, failure_message, ncols_hint
from .compute.grid import Block, PlaneSpec
from .fmu import remove_stale_extracted
from .settings import UsageError
from .store.blocks import BlockStore

__all__ = ["connect", "default_workers", "local_cluster", "run_blocks", "run_blocks_threads",
           "serial_is_faster", "task_failure"]

#: Seconds a LocalCluster of this machine's cores takes to start and take the first task
#: (spawned processes that import numpy, fmpy and the harness): about 2–4 s on two cores.
CLUSTER_START_S = 3.0
#: Mesh periods per CPU second of one core at 128 substeps per period, with and without λ₁,
#: cell by cell (one FMU instance per cell; False) and as ensemble members (True): conservative
#: round figures of the harness's blocks on this project's machine, 2026-12-17 (cell by cell
#: 24 000 with the variational λ₁, 34 000 without; ensembles of 20-32 members 38 000 and
#: 87 000 on Eₙ 0.1-0.6 × ω 0.7-0.9, 31 000 without λ₁ on Fig. 5's high-Eₙ cells).
PERIODS_PER_S = {False: {True: 15_000.0, False: 30_000.0},
                 True: {True: 25_000.0, False: 50_000.0}}
#: Seconds to connect to an existing scheduler, and to wait for its first worker.
CONNECT_S = 10.0
#: Seconds to close the client and the LocalCluster.
CLOSE_S = 10.0
WORKERS_S = float(os.environ.get("GEARSIM_WORKERS_WAIT_S", "30"))


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def serial_is_faster(cells: int, periods_per_cell: int, *, lyapunov: bool,
                     steps_per_period: int = 128, workers: int | None = None,
                     lyapunov_periods: int | None = None, ensemble: bool = False
                     ) -> tuple[bool, float]:
    """(True if one process computes the plane faster than a LocalCluster of ``workers``
    processes, the estimated serial seconds): serial takes T = cells · (periods with λ₁ /
    rate with λ₁ + the other periods / rate without), the cluster :data:`CLUSTER_START_S` +
    T / workers, so serial wins while T (1 − 1/workers) < :data:`CLUSTER_START_S`. The rates
    are :data:`PERIODS_PER_S` (of ensemble members when ``ensemble``: ensembles of at least
    two registers' worth, 8 members, reach them) scaled by 128 /
    ``steps_per_period``; λ₁ is on for ``lyapunov_periods`` of each cell's periods (default:
    all of them when ``lyapunov``). (A plane on this machine needs no cluster at all:
    :func:`run_blocks_threads`; this is the estimate the progress line gives.)"""
    n = workers or default_workers()
    scale = 128.0 / max(1, int(steps_per_period))
    on = (periods_per_cell if lyapunov_periods is None else
          max(0, min(int(lyapunov_periods), periods_per_cell))) if lyapunov else 0
    rate = PERIODS_PER_S[bool(ensemble)]
    serial = cells * (on / (rate[True] * scale) + (periods_per_cell - on) / (rate[False] * scale))
    return n <= 1 or serial * (1.0 - 1.0 / n) < CLUSTER_START_S, serial


def run_blocks_threads(spec: PlaneSpec, pending: list[Block], store: BlockStore,
                       results: dict[int, dict[str, Any]], bar, threads: int) -> None:
    """Compute ``pending`` in this process on ``threads`` threads, each with its own FMU
    instances (:func:`gearsim.compute.cells.compute_block`), writing each block to ``store``
    as it arrives (in this thread), adding it to ``results`` and advancing ``bar``.

    The FMU's ``doStep`` releases the GIL (fmpy calls it through ctypes) and the instances
    share nothing, so the threads run on as many cores; what holds the GIL between steps (the
    classification, a few ``getReal`` per step) is a few per cent of a block. Unlike a
    LocalCluster nothing is started: no worker process imports numpy, fmpy and the harness
    again (about 1.5 CPU s each) and no block travels through pickles. A block that raises
    (nothing but a bug: :func:`compute_block` fails cells, not blocks) has its cells
    ``failed`` with the cause and is not written. Ctrl-C cancels the blocks not started; the
    running ones finish their current block."""
    import concurrent.futures

    pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, threads),
                                                 thread_name_prefix="gearsim-block")
    futures: dict[Any, Block] = {}
    task = compute_block
    if getattr(spec, "stability", False):  # the block and its periodic cells' orbits
        from .orbits.floquet import compute_block_stability as task
    try:
        futures = {pool.submit(task, spec, b): b for b in pending}
        for fut in concurrent.futures.as_completed(futures):
            b = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - record, don't persist
                why = _one_line(failure_message(exc))
                res = failed_block(spec, b, f"block failed: {why}", ncols=ncols_hint(results))
                print(f"plane: block {b.id} failed ({why}); its cells are 'failed' and "
                      "--resume recomputes them", file=sys.stderr)
            else:
                store.write(res)
            results[b.id] = res
            bar.update(b.size)
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _harness_imports() -> str:
    """Run on a worker: the harness's compute module is importable there (this function is
    sent by reference, so a worker without the package fails to unpickle it)."""
    from .compute import cells

    return cells.__name__


def _check_workers(client, scheduler: str) -> None:
    """The cluster at ``scheduler`` has workers within :data:`WORKERS_S` and they import the
    harness; a :class:`gearsim.settings.UsageError` otherwise."""
    try:
        client.wait_for_workers(1, timeout=WORKERS_S)
    except (TimeoutError, OSError):
        raise UsageError("--scheduler", scheduler, f"a scheduler with workers (none joined "
                                                   f"within {WORKERS_S:g} s)") from None
    try:
        client.run(_harness_imports)
    except Exception as e:  # noqa: BLE001 - whatever the worker raised
        raise UsageError("--scheduler", scheduler, "workers that import the harness (start "
                                                   "them with .venv/bin/dask worker; "
                                                   f"{_one_line(failure_message(e))})") from None


def local_cluster(workers: int | None = None):
    """A ``LocalCluster`` of ``workers`` (default: this machine's cores) processes with one
    thread each, no dashboard, quiet logs; use it as a context manager."""
    import logging

    import signal
    import threading

    from distributed import LocalCluster

    def start():
        return LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                            processes=True, dashboard_address=None, silence_logs=logging.ERROR)

    if threading.current_thread() is not threading.main_thread():
        return start()
    if _spawn_ignores_sigint():
        # The workers ignore SIGINT by themselves: the cluster starts in a thread, and a
        # Ctrl-C meanwhile lets that start finish (distributed's start does not survive being
        # interrupted half-way), then closes the cluster and goes on as KeyboardInterrupt.
        box: list[Any] = []

        def run() -> None:
            try:
                box.append(start())
            except BaseException as e:  # noqa: BLE001 - handed to the main thread
                box.append(e)

        starter = threading.Thread(target=run, name="gearsim-cluster-start", daemon=True)
        starter.start()
        try:
            while starter.is_alive():
                starter.join(0.05)
        except KeyboardInterrupt:
            starter.join(CLUSTER_START_S * 10)
            if box and not isinstance(box[0], BaseException):
                with contextlib.suppress(Exception):
                    box[0].close(timeout=CLOSE_S)
                remove_stale_extracted()
            raise
        if isinstance(box[0], BaseException):
            raise box[0]
        return box[0]
    # The worker processes inherit an ignored SIGINT: Ctrl-C (sent to the whole process group)
    # then stops the client alone, which closes the cluster, instead of every worker printing
    # its own traceback. (A Ctrl-C while the cluster starts is ignored too; within
    # workers_ignore_sigint() it is not.)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return start()
    finally:
        signal.signal(signal.SIGINT, previous)


#: The interpreter wrapper the spawned worker processes start through (SIGINT ignored).
WORKER_PYTHON = pathlib.Path(__file__).with_name("worker-python")


def _spawn_ignores_sigint() -> bool:
    import multiprocessing.spawn

    return os.fsdecode(multiprocessing.spawn.get_executable()) == str(WORKER_PYTHON)


@contextlib.contextmanager
def workers_ignore_sigint():
    """Within: the processes multiprocessing spawns (a LocalCluster's workers, those its
    nannies restart included) start through :data:`WORKER_PYTHON`, with SIGINT ignored from
    their first instruction, so that :func:`local_cluster` need not ignore SIGINT in this
    process while they start (a Ctrl-C then stops the start too). Without a usable wrapper
    (not POSIX, not spawned, the file missing) nothing changes."""
    import multiprocessing.spawn

    import dask

    method = dask.config.get("distributed.worker.multiprocessing-method", "spawn")
    if (os.name != "posix" or method != "spawn" or not os.access(WORKER_PYTHON, os.X_OK)
            or _spawn_ignores_sigint()):
        yield
        return
    exe = multiprocessing.spawn.get_executable()
    env = os.environ.get("GEARSIM_WORKER_PYTHON")
    os.environ["GEARSIM_WORKER_PYTHON"] = os.fsdecode(exe)
    multiprocessing.spawn.set_executable(str(WORKER_PYTHON))
    try:
        yield
    finally:
        multiprocessing.spawn.set_executable(exe)
        if env is None:
            os.environ.pop("GEARSIM_WORKER_PYTHON", None)
        else:
            os.environ["GEARSIM_WORKER_PYTHON"] = env


def _one_line(text: str) -> str:
    """``text`` on one line (dask's messages span several)."""
    return " ".join(text.split())


def task_failure(exc: BaseException, client=None, lost: dict[str, str] | None = None) -> str:
    """One line saying why a block's task failed: the worker's own exception; for a task
    whose workers died (``KilledWorker``) the last one's address and how it went (``lost``:
    worker address -> e.g. "killed by signal 9", from the LocalCluster's nannies); for a task
    the scheduler cancelled or forgot, the reason it gave and the cluster's state then (the
    connection lost, no workers left) instead of a bare "already forgotten"."""
    from distributed import KilledWorker

    lost = lost or {}
    if isinstance(exc, KilledWorker):
        addr = getattr(exc.last_worker, "address", str(exc.last_worker))
        ended = "".join(f"; worker {p} {h}" for p, h in sorted(lost.items()))
        return (f"its worker died while running it, {exc.allowed_failures + 1} times (last "
                f"{addr}{ended}; see that worker's log)")
    import asyncio
    import concurrent.futures

    if isinstance(exc, (asyncio.CancelledError, concurrent.futures.CancelledError)):
        reason = getattr(exc, "reason", None) or "no reason given"
        state = ""
        if client is not None:
            status = getattr(client, "status", "?")
            if status != "running":
                state = f"; the connection to the scheduler was lost (client {status})"
            else:
                try:
                    n = len(client.scheduler_info().get("workers", {}))
                except Exception:  # noqa: BLE001 - the state is a hint only
                    n = -1
                if n == 0:
                    state = "; the scheduler has no worker left"
        state += "".join(f"; worker {p} {h}" for p, h in sorted(lost.items()))
        return _one_line(f"the scheduler cancelled it ({reason}){state}")
    return _one_line(failure_message(exc))


class _LostWorkers:
    """The nannies' reports of worker processes that ended (``"pid 1234" -> "killed by
    signal 9"``), read from the ``distributed.nanny`` log (INFO) while a LocalCluster runs;
    the records below the level the log had are not passed on (the cluster stays quiet)."""

    def __init__(self) -> None:
        import logging

        self.lost: dict[str, str] = {}
        self.logger = logging.getLogger("distributed.nanny")
        self.handler = logging.Handler(logging.INFO)
        self.handler.emit = self._emit  # type: ignore[method-assign]

    def _emit(self, record) -> None:
        import re

        m = re.search(r"Worker process (\d+) (was killed by (?:unknown )?signal ?\d*|exited with "
                      r"status -?\d+)", record.getMessage())
        if m:
            self.lost[f"pid {m.group(1)}"] = m.group(2).replace("was ", "")

    def __enter__(self) -> "_LostWorkers":
        import logging

        self.level, self.propagate = self.logger.level, self.logger.propagate
        self.threshold = self.logger.getEffectiveLevel()
        self.logger.addHandler(self.handler)
        self.logger.setLevel(min(self.threshold, logging.INFO))
        self.logger.propagate = False
        self.forward = logging.Handler(self.threshold)
        self.forward.emit = self._forward  # type: ignore[method-assign]
        self.logger.addHandler(self.forward)
        return self

    def _forward(self, record) -> None:
        parent = self.logger.parent
        if parent is not None:
            parent.handle(record)

    def __exit__(self, *exc) -> None:
        self.logger.removeHandler(self.handler)
        self.logger.removeHandler(self.forward)
        self.logger.setLevel(self.level)
        self.logger.propagate = self.propagate


def connect(scheduler: str, path: pathlib.Path):
    """(client, the FMU scattered to every worker, seconds taken) for the existing cluster
    at ``scheduler``, checked: reachable, with workers that import the harness; a
    :class:`gearsim.settings.UsageError` otherwise (nothing is written before it)."""
    from distributed import Client

    t0 = time.perf_counter()
    try:
        client = Client(scheduler, timeout=f"{CONNECT_S:g}s")
    except (OSError, TimeoutError) as e:
        raise UsageError("--scheduler", scheduler, f"a reachable dask scheduler "
                                                   f"({_one_line(failure_message(e))})") from None
    try:
        _check_workers(client, scheduler)
        blob = client.scatter(path.read_bytes(), broadcast=True)
    except BaseException:
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_S)
        raise
    return client, blob, time.perf_counter() - t0


def run_blocks(spec: PlaneSpec, pending: list[Block], store: BlockStore,
               results: dict[int, dict[str, Any]], bar, workers: int | None,
               scheduler: str | None, path: pathlib.Path, session=None) -> float:
    """Compute ``pending`` on a dask cluster (a LocalCluster of ``workers`` processes, or the
    one at ``scheduler``, connected already if ``session`` is :func:`connect`'s result),
    writing each block to ``store`` as it arrives, adding it to ``results`` and advancing
    ``bar`` (``update(cells)``); returns the seconds spent starting the cluster and
    connecting. A block whose task fails has its cells ``failed`` with the cause
    (:func:`task_failure`), one line on stderr, and is not written (``resume`` recomputes it)."""
    with workers_ignore_sigint() if scheduler is None else contextlib.nullcontext():
        return _run_blocks(spec, pending, store, results, bar, workers, scheduler, path,
                           session)


class _SyncCancelRace(logging.Filter):
    """Drops one log record of distributed's: a Ctrl-C that reaches the main thread in
    ``fut.result()`` before the client's event loop has started the call makes
    ``distributed.utils.sync`` schedule its ``cancel``, which then fails with a NameError (the
    future it would cancel was never made) and is logged by tornado with its traceback. There
    was nothing to cancel; the run stops as after any Ctrl-C. Other records pass."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if not isinstance(exc, NameError):
            return True
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code if tb is not None else None
        return not (code is not None and code.co_name == "cancel"
                    and pathlib.PurePath(code.co_filename).match("distributed/utils.py"))


def _run_blocks(spec, pending, store, results, bar, workers, scheduler, path, session):
    from distributed import Client, as_completed

    t0 = time.perf_counter()
    cluster = None
    watch = _LostWorkers()
    if scheduler is None:
        cluster = local_cluster(workers)
        client = Client(cluster)
        blob = None
        startup = time.perf_counter() - t0
    else:
        client, blob, startup = session if session is not None else connect(scheduler, path)
    token = spec.digest()
    by_key = {}
    futures = []
    race = _SyncCancelRace()
    tornado_log = logging.getLogger("tornado.application")
    tornado_log.addFilter(race)
    try:
        task = compute_block
        if getattr(spec, "stability", False):  # the block and its periodic cells' orbits
            from .orbits.floquet import compute_block_stability as task
        with watch:
            for b in pending:
                fut = client.submit(task, spec, b, blob,
                                    key=f"plane-{token}-{b.id:05d}", pure=False, retries=1)
                by_key[fut.key] = b
                futures.append(fut)
            for fut in as_completed(futures):
                b = by_key[fut.key]
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: record, don't persist
                    why = task_failure(exc, client, watch.lost)
                    res = failed_block(spec, b, f"block task failed: {why}",
                                       ncols=ncols_hint(results))
                    print(f"plane: block {b.id} failed ({why}); its cells are 'failed' and "
                          "--resume recomputes them", file=sys.stderr)
                else:
                    store.write(res)
                results[b.id] = res
                bar.update(b.size)
                fut.release()
    except KeyboardInterrupt:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    finally:
        # Bounded: a cluster whose workers were killed with us must not hold the exit.
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_S)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_S)
            # The FMUs extracted by workers that were stopped before their exit handlers ran.
            remove_stale_extracted()
        tornado_log.removeFilter(race)
    return startup
