"""The local workers of a batch: one host process that imports once and forks N Dask workers, restarting the dead.

A ``LocalCluster`` of processes starts every worker as a fresh interpreter (multiprocessing ``spawn``) behind a
nanny, *after* the batch's own process has imported Dask and started the scheduler; each worker then imports Dask
and, at its first task, apdesk's export code and OpenCV. On two cores that is about a second of start-up in which
no pair is made, a quarter of the exports' own time at a pair a second. This module does the same job cheaper:

1. :class:`LocalWorkers` (in the batch's process) starts the *host*, ``python -m apdesk.batch.worker_host``, at
   once — before that process imports Dask — so the host's imports run on the other core meanwhile.
2. The host imports ``distributed`` and the task code (:mod:`apdesk.batch.engine`, with the export pipeline and
   OpenCV) once, applies :data:`LEAN_CONFIG`, and waits for the scheduler's address on its standard input.
3. It forks :attr:`workers` worker processes (no thread is running in the host when it forks); each one runs a
   ``distributed.Worker`` with one thread, already holding every module a task needs.
4. A worker that dies while the batch runs (killed, out of memory) is replaced by a new fork — the nanny's job —
   and the scheduler gives the dead worker's task to a worker again (Dask's ``allowed-failures``), so a killed
   worker still finishes the batch. At most :data:`MAX_RESTARTS` replacements per batch (a worker that cannot
   stay up is not restarted for ever; the batch then finishes on the others or reports ``worker_died``).
5. End of the host's standard input (the batch closed it, or its process died): every worker is asked to stop
   (SIGTERM: the worker closes and leaves the scheduler), killed after :data:`STOP_GRACE_S`, reaped; then the
   host exits and the batch's process reaps it. Every process is a child of the one before it and waited for,
   so the operating system's accounting of the batch covers the workers too.

The workers ignore Ctrl+C: the batch's process handles it (the cancel flag, then it closes the host's input).
POSIX only (``os.fork``); elsewhere the engine uses a ``LocalCluster`` with nannies.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import subprocess
import sys
import time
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


def start_local_workers(workers: int | None = None) -> "LocalWorkers | None":
    """The host of ``workers`` local workers (default: the number of cores), started now; ``None`` where the
    workers cannot be forked. Call it first, before importing Dask or the export code: the host's imports
    then run while this process does its own."""
    if not forking_available():
        return None
    n = max(1, workers or default_workers())
    return LocalWorkers(n, opencv_threads_per_worker(n))


# ---------------------------------------------------------------------------------------------------------------
# the batch's side
# ---------------------------------------------------------------------------------------------------------------
class LocalWorkers:
    """The host process of ``workers`` local workers (started at once; see the module docstring).

    Parameters
    ----------
    workers : int
        Worker processes (one thread each).
    opencv_threads : int
        ``cv2.setNumThreads`` in every worker (the cores divided among the workers).
    """

    def __init__(self, workers: int, opencv_threads: int):
        import apdesk

        self.workers = workers
        self.opencv_threads = opencv_threads
        self.connected = False
        env = dict(os.environ, **WORKER_ENVIRONMENT)
        # the host must import this apdesk (a checkout on sys.path, not only an installed copy)
        root = str(Path(apdesk.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        self.process = subprocess.Popen(
            [sys.executable, "-m", HOST_MODULE, "--workers", str(workers), "--opencv-threads", str(opencv_threads)],
            stdin=subprocess.PIPE, env=env)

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


# ---------------------------------------------------------------------------------------------------------------
# the host's side (``python -m apdesk.batch.worker_host``)
# ---------------------------------------------------------------------------------------------------------------
def _read_address() -> str | None:
    """The scheduler's address, one line on standard input (``None`` at end of input: nothing to do)."""
    data = b""
    while not data.endswith(b"\n"):
        chunk = os.read(0, 4096)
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


def _start_worker(address: str) -> int:
    """Fork one worker process; its pid (in the child: run the worker, then exit)."""
    pid = os.fork()
    if pid:
        return pid
    code = 0
    try:
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)  # the host's input is the batch's: only the host watches it
        os.close(devnull)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        import asyncio

        asyncio.run(_serve(address))
    except BaseException:  # noqa: BLE001 - a forked child must never return into the host's loop
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        sys.stderr.flush()
        os._exit(code)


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
            time.sleep(0.02)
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


def serve(workers: int, opencv_threads: int) -> int:
    """The host: import, wait for the address, fork and keep ``workers`` workers until the end of input."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the batch's to handle
    import logging

    import cv2
    import dask
    import distributed  # noqa: F401 - imported once here, inherited by every fork

    import apdesk.batch.engine  # noqa: F401 - the task code, with the export pipeline and OpenCV

    dask.config.set(LEAN_CONFIG)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    cv2.setNumThreads(opencv_threads)
    address = _read_address()
    if address is None:
        return 0
    children = {_start_worker(address) for _ in range(workers)}
    restarts = 0
    while True:
        readable, _, _ = select.select([0], [], [], 0.2)
        if readable and not os.read(0, 4096):
            break  # end of input: the batch is over (or its process died)
        while children:
            pid, _status = os.waitpid(-1, os.WNOHANG)
            if not pid:
                break
            children.discard(pid)
            if restarts < MAX_RESTARTS:
                restarts += 1
                children.add(_start_worker(address))
    _stop(children)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m {HOST_MODULE}", description="apdesk batch's local workers")
    parser.add_argument("--workers", type=int, required=True)
    parser.add_argument("--opencv-threads", type=int, default=1)
    args = parser.parse_args(argv)
    return serve(max(1, args.workers), max(1, args.opencv_threads))


if __name__ == "__main__":
    sys.exit(main())
