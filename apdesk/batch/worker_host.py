"""The local workers of a batch: one host process that holds the task code and forks N Dask workers, restarting the dead.

A ``LocalCluster`` of processes starts every worker as a fresh interpreter (multiprocessing ``spawn``) behind a
nanny, *after* the batch's own process has imported Dask and started the scheduler; each worker then imports Dask
and, at its first task, apdesk's export code and OpenCV. On two cores that is about a second of start-up in which
no pair is made, a quarter of the exports' own time at a pair a second. This module does the same job cheaper.
The *host* is a process that holds ``distributed`` and the task code (:mod:`apdesk.batch.engine`, with the export
pipeline and OpenCV) already imported, with :data:`LEAN_CONFIG` applied; it is made in one of two ways:

- **a fork of the batch's process** (:func:`can_fork_this_process`: Linux, the process single-threaded, i.e.
  before the scheduler's threads start — the command line's case): the batch has imported all of it anyway, so
  nothing is imported twice and the host exists a millisecond later (:meth:`LocalWorkers.forked`);
- **a new interpreter**, ``python -m apdesk.batch.worker_host`` (a process with threads — the window's batch
  runs in a thread — or not Linux): started as early as the caller can, so that its imports run on another core
  while the caller does its own (:func:`start_local_workers`).

Then, the same either way:

1. The host waits for the scheduler's address on its control pipe (the spawned host: its standard input).
2. It forks :attr:`workers` worker processes (no thread is running in the host when it forks); each one runs a
   ``distributed.Worker`` with one thread, already holding every module a task needs.
3. A worker that dies while the batch runs (killed, out of memory) is replaced by a new fork — the nanny's job —
   and the scheduler gives the dead worker's task to a worker again (Dask's ``allowed-failures``), so a killed
   worker still finishes the batch. At most :data:`MAX_RESTARTS` replacements per batch (a worker that cannot
   stay up is not restarted for ever; the batch then finishes on the others or reports ``worker_died``).
4. End of the control pipe (the batch closed it, or its process died): every worker is asked to stop (SIGTERM:
   the worker closes and leaves the scheduler), killed after :data:`STOP_GRACE_S`, reaped; then the host leaves
   at once (``os._exit``: nothing of an interpreter's tear-down, which takes a third of a second with Dask
   loaded) and the batch's process reaps it. Every process is a child of the one before it and waited for, so
   the operating system's accounting of the batch covers the workers too.

The workers ignore Ctrl+C: the batch's process handles it (the cancel flag, then it closes the host's pipe).
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import select
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

#: Dask settings of the batch's scheduler and workers: no statistical profiler sampling every thread each 10 ms,
#: the event loop's health tick and the system monitor once a second instead of every 20 / 500 ms, no GIL
#: monitor, and no work stealing (every task is one pair, queued on the scheduler until a thread is free). They
#: cost the default cluster about 10 % of a core per process while the exports run.
LEAN_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "1s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.system-monitor.disk": False,
    "distributed.scheduler.work-stealing": False,
    "distributed.worker.memory.monitor-interval": "1s",
}

#: The environment a Dask nanny gives its worker processes (``distributed.nanny.pre-spawn-environ``'s defaults):
#: one thread for the BLAS libraries (the exports' matrices are tiny) and glibc returning freed memory early.
WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                      "MALLOC_TRIM_THRESHOLD_": "65536"}

#: The module the host runs as (``python -m``).
HOST_MODULE = "apdesk.batch.worker_host"
#: Replacements of dead workers per batch, beyond which the host lets the batch finish on the others.
MAX_RESTARTS = 16
#: How long a stopping worker may take to close before it is killed (seconds).
STOP_GRACE_S = 10.0
#: How long :meth:`LocalWorkers.close` waits for the host (seconds) before killing it.
HOST_EXIT_TIMEOUT_S = STOP_GRACE_S + 5.0


def forking_available() -> bool:
    """Whether the host can fork its workers (POSIX)."""
    return hasattr(os, "fork")


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def opencv_threads_per_worker(workers: int) -> int:
    """OpenCV's threads in each of ``workers`` local workers: the cores shared among them (at least 1)."""
    return max(1, default_workers() // max(1, workers))


def prefer_single_threaded_blas() -> None:
    """Ask for one BLAS thread in this process (the workers' :data:`WORKER_ENVIRONMENT`), unless said otherwise.

    Only before numpy is imported does it count: OpenBLAS then starts no thread pool, this process stays
    single-threaded until its scheduler starts, and the workers can be forked from it
    (:func:`can_fork_this_process`). A value the user set is kept.
    """
    if "numpy" in sys.modules:
        return
    for name, value in WORKER_ENVIRONMENT.items():
        if name.endswith("_NUM_THREADS"):
            os.environ.setdefault(name, value)


def can_fork_this_process() -> bool:
    """Whether the host may be a fork of this process: Linux (``/proc/self/task`` lists the threads, native ones
    included) and this process runs one thread only — a fork copies no thread, and a lock held by another one
    (in the allocator, in a logging handler, in Qt) would stay locked in the child for ever."""
    if not (forking_available() and sys.platform.startswith("linux")):
        return False
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


def start_local_workers(workers: int | None = None) -> "LocalWorkers | None":
    """The host of ``workers`` local workers (default: the number of cores) as a new interpreter, started now;
    ``None`` where the workers cannot be forked, or where the engine will fork this process instead
    (:func:`can_fork_this_process` — then nothing is started here; see :meth:`LocalWorkers.forked`). Call it
    first, before importing Dask or the export code: a new host's imports then run while this process does its
    own."""
    if not forking_available() or can_fork_this_process():
        return None
    n = max(1, workers or default_workers())
    return LocalWorkers(n, opencv_threads_per_worker(n))


# ---------------------------------------------------------------------------------------------------------------
# the batch's side
# ---------------------------------------------------------------------------------------------------------------
class _ForkedHost:
    """The forked host as the batch sees it: its pid and control pipe, with the few ``Popen`` methods used."""

    def __init__(self, pid: int, control: int):
        self.pid = pid
        self.stdin = os.fdopen(control, "wb")
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped by someone else: gone all the same
                self.returncode = -1
            else:
                if pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(f"worker host {self.pid}", timeout)
            time.sleep(0.005)
        return self.returncode

    def kill(self) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


class LocalWorkers:
    """The host process of ``workers`` local workers (started at once; see the module docstring).

    Parameters
    ----------
    workers : int
        Worker processes (one thread each).
    opencv_threads : int
        ``cv2.setNumThreads`` in every worker (the cores divided among the workers).

    ``LocalWorkers(workers, opencv_threads)`` starts a new interpreter as the host;
    :meth:`LocalWorkers.forked` forks this process instead.
    """

    def __init__(self, workers: int, opencv_threads: int, *, process: Any = None):
        self.workers = workers
        self.opencv_threads = opencv_threads
        self.connected = False
        self.process = process if process is not None else self._spawn(workers, opencv_threads)

    @staticmethod
    def _spawn(workers: int, opencv_threads: int) -> subprocess.Popen:
        import apdesk

        env = dict(os.environ, **WORKER_ENVIRONMENT)
        # the host must import this apdesk (a checkout on sys.path, not only an installed copy)
        root = str(Path(apdesk.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        return subprocess.Popen(
            [sys.executable, "-m", HOST_MODULE, "--workers", str(workers), "--opencv-threads", str(opencv_threads)],
            stdin=subprocess.PIPE, env=env)

    @classmethod
    def forked(cls, workers: int, opencv_threads: int) -> "LocalWorkers":
        """The host as a fork of this process, which must be single-threaded (:func:`can_fork_this_process`) and
        have imported the task code (:func:`import_task_code`): the host and its workers inherit every module.

        The host's objects are out of the garbage collector's reach (``gc.freeze`` before the fork, as Python's
        documentation advises): the collector's passes in the workers then do not touch, and so copy, the pages
        they share with this process. This process takes its own objects back at once (``gc.unfreeze``).
        """
        if not can_fork_this_process():
            raise RuntimeError("the worker host can be forked only from a single-threaded process on Linux")
        read_end, write_end = os.pipe()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()  # nothing buffered here is written twice by the child
        gc.freeze()
        try:
            pid = os.fork()
        except BaseException:
            gc.unfreeze()
            os.close(read_end)
            os.close(write_end)
            raise
        if pid == 0:  # the host
            code = 1
            try:
                os.close(write_end)
                code = _serve_forked(read_end, workers, opencv_threads)
            except BaseException:  # noqa: BLE001 - a forked child must never return into the batch's code
                traceback.print_exc()
            finally:
                _leave(code)
        gc.unfreeze()
        os.close(read_end)
        return cls(workers, opencv_threads, process=_ForkedHost(pid, write_end))

    def connect(self, scheduler_address: str) -> None:
        """Tell the host where the scheduler listens: it forks the workers, which connect to it."""
        assert self.process.stdin is not None
        self.process.stdin.write(scheduler_address.encode("utf-8") + b"\n")
        self.process.stdin.flush()
        self.connected = True

    def running(self) -> bool:
        return self.process.poll() is None

    def close(self) -> None:
        """Stop the workers and the host, and reap it (the workers close, else are killed); a host that was
        never connected (no worker forked yet) is killed at once. Closing twice does nothing more."""
        if not self.connected and self.process.poll() is None:
            self.process.kill()
        if self.process.stdin is not None and not self.process.stdin.closed:
            try:
                self.process.stdin.close()
            except OSError:  # the host is gone already (a broken pipe)
                pass
        try:
            self.process.wait(timeout=HOST_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def import_task_code() -> None:
    """Import everything a worker needs: ``distributed`` and the task code (:mod:`apdesk.batch.engine`, with the
    export pipeline and OpenCV) — what the host holds before it forks its workers."""
    import distributed  # noqa: F401 - imported once, inherited by every fork

    import apdesk.batch.engine  # noqa: F401 - the task code, with the export pipeline and OpenCV


# ---------------------------------------------------------------------------------------------------------------
# the host's side
# ---------------------------------------------------------------------------------------------------------------
def _leave(code: int) -> None:
    """End a forked process (host or worker) at once: flush its output, skip the interpreter's tear-down."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _read_address(control: int) -> str | None:
    """The scheduler's address, one line on the control pipe (``None`` at its end: nothing to do)."""
    data = b""
    while not data.endswith(b"\n"):
        chunk = os.read(control, 4096)
        if not chunk:
            return None
        data += chunk
    return data.decode("utf-8").strip() or None


async def _serve(address: str) -> None:
    import asyncio

    from distributed import Worker

    worker = Worker(address, nthreads=1, memory_limit=0)
    loop = asyncio.get_running_loop()
    loop.add_signal_handler(signal.SIGTERM, lambda: asyncio.ensure_future(worker.close(reason="batch finished")))
    await worker
    await worker.finished()


def _start_worker(address: str, control: int) -> int:
    """Fork one worker process; its pid (in the child: run the worker, then exit)."""
    pid = os.fork()
    if pid:
        return pid
    code = 0
    try:
        if control != 0:
            os.close(control)  # only the host watches the batch's pipe
        devnull = os.open(os.devnull, os.O_RDONLY)
        if devnull != 0:
            os.dup2(devnull, 0)  # the batch's input (a spawned host's control pipe) is not the worker's
            os.close(devnull)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        import asyncio

        asyncio.run(_serve(address))
    except BaseException:  # noqa: BLE001 - a forked child must never return into the host's loop
        traceback.print_exc()
        code = 1
    finally:
        _leave(code)


def _stop(children: set[int]) -> None:
    """SIGTERM every worker, SIGKILL those still running after :data:`STOP_GRACE_S`, reap them all."""
    for pid in children:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + STOP_GRACE_S
    while children and time.monotonic() < deadline:
        pid, _status = os.waitpid(-1, os.WNOHANG)
        if pid:
            children.discard(pid)
        else:
            time.sleep(0.005)
    for pid in children:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    for pid in list(children):
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:
            pass


def _serve_forked(control: int, workers: int, opencv_threads: int) -> int:
    """The forked host: the batch's signal handlers and log file are not its own; then :func:`serve`."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # as a spawned host (the batch's handler unwinds the batch)
    for handler in list(logging.getLogger("apdesk").handlers):
        logging.getLogger("apdesk").removeHandler(handler)  # not closed: the batch's process still writes there
    return serve(workers, opencv_threads, control)


def serve(workers: int, opencv_threads: int, control: int = 0) -> int:
    """The host: the task code imported, wait for the address on ``control``, fork and keep ``workers`` workers
    until the end of ``control``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the batch's to handle
    import_task_code()  # nothing more in a forked host: all imported already
    import cv2
    import dask

    dask.config.set(LEAN_CONFIG)
    cv2.setNumThreads(opencv_threads)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    address = _read_address(control)
    if address is None:
        return 0
    children = {_start_worker(address, control) for _ in range(workers)}
    restarts = 0
    while True:
        readable, _, _ = select.select([control], [], [], 0.2)
        if readable and not os.read(control, 4096):
            break  # end of input: the batch is over (or its process died)
        while children:
            pid, _status = os.waitpid(-1, os.WNOHANG)
            if not pid:
                break
            children.discard(pid)
            if restarts < MAX_RESTARTS:
                restarts += 1
                children.add(_start_worker(address, control))
    _stop(children)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m {HOST_MODULE}", description="apdesk batch's local workers")
    parser.add_argument("--workers", type=int, required=True)
    parser.add_argument("--opencv-threads", type=int, default=1)
    args = parser.parse_args(argv)
    return serve(max(1, args.workers), max(1, args.opencv_threads))


if __name__ == "__main__":
    _leave(main())
