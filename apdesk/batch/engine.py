"""The batch engine: every pair's export one task on Dask distributed, all-or-nothing per pair.

:func:`run_batch` takes the :class:`~apdesk.batch.jobs.PairJob` of every pair and an output folder ``DIR``:

1. The manifest (:mod:`apdesk.batch.manifest`) is read; a pair whose inputs and settings have the key recorded
   for its finished products is *skipped*; a pair that could not be read *fails* at once (its error code).
2. The others are submitted, one task each (:func:`export_pair`), to a local cluster — a scheduler in this
   process and ``workers`` worker processes (one thread each; default: the number of cores) forked by one host
   holding the task code (:mod:`apdesk.batch.worker_host`; a fork of this process where it can be) — or to an
   existing scheduler
   (``scheduler``: its address; the photographs must be readable and ``DIR`` writable at the same paths on every
   worker). A task is exactly ``apdesk export PROJECT --out DIR/<name>`` (:func:`apdesk.export.pipeline.run_export`
   with the same inputs and options), so its files are byte-identical; the writer's commit journal makes each
   pair's output all-or-nothing (:mod:`apdesk.export.writer`).
3. As tasks finish the manifest is updated (atomically) and ``on_progress`` is called. A pair that fails is
   reported with its error code; the others go on. A worker that dies (killed, out of memory) takes its task
   with it: the host forks a new worker, the scheduler gives the task to a worker again (Dask's
   ``allowed-failures``, 3 by default), whose export first completes or undoes the dead one's half-made commit in
   that folder.
4. Cancel (``cancel`` set, Ctrl+C in the caller's thread): a flag file in ``DIR`` tells every task to stop — a
   task not yet started returns at once, a running export stops between strips and removes its unfinished files
   (:class:`apdesk.export.resample.ExportCancelled`); after a grace period a local cluster is shut down all the
   same. Then every folder of an unfinished pair is recovered (:func:`apdesk.export.writer.recover_output_directory`:
   the commits of dead exports completed or undone, their hidden files removed) and removed when it is empty, so
   no partial pair is left.
"""

from __future__ import annotations

import contextlib
import logging
import os
import resource
import secrets
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from apdesk.batch.jobs import DEFAULT_PRODUCTS, BatchError, PairJob, dense_options_for, export_options_for
from apdesk.batch.manifest import Manifest, pair_key
from apdesk.batch.progress import BatchProgress
from apdesk.batch.worker_host import (LEAN_CONFIG, LocalWorkers, can_fork_this_process, default_workers,
                                      forking_available, import_task_code, opencv_threads_per_worker)
from apdesk.errors import ApdeskError
from apdesk.export.dense import DenseOptions, plan_dense, write_dense
from apdesk.export.pipeline import (ExportInputs, ExportOptions, check_output_dir, is_protected, plan_export,
                                    write_export)
from apdesk.export.resample import ExportCancelled
from apdesk.export.writer import OutputSet, recover_output_directory
from apdesk.io.images import image_size, load_image
from apdesk.logs import write_internal_error_log

logger = logging.getLogger(__name__)

#: How often a running export looks for the cancel flag (seconds; checked between strips).
CANCEL_CHECK_INTERVAL_S = 0.2
#: How long a cancel waits for the running exports to stop by themselves before a local cluster is shut down.
CANCEL_GRACE_S = 10.0
#: How long to wait for a scheduler given by its address.
SCHEDULER_TIMEOUT_S = 10.0
#: How long the local workers may take to start (seconds).
WORKERS_START_TIMEOUT_S = 60.0
#: The wait between two looks at the tasks (seconds): how soon a cancel is noticed.
POLL_INTERVAL_S = 0.2

DONE, SKIPPED, FAILED, CANCELLED = "done", "skipped", "failed", "cancelled"


@dataclass(frozen=True)
class BatchSettings:
    """How to run a batch.

    ``workers``: processes of the local cluster (default: the number of cores); ``scheduler``: the address of an
    existing Dask scheduler instead (``tcp://host:8786``). ``protected_dirs``: folders never written into (the
    bundled demo data), as :class:`~apdesk.export.pipeline.ExportOptions`.
    """

    products: tuple[str, ...] = DEFAULT_PRODUCTS
    workers: int | None = None
    scheduler: str | None = None
    protected_dirs: tuple[Path, ...] = ()


@dataclass
class PairOutcome:
    """What became of one pair: ``status`` is ``done``, ``skipped``, ``failed`` (``code``, ``message``) or
    ``cancelled``; ``files`` the files written (names, commit order); ``seconds`` the task's time on its worker;
    ``worker`` ``host:pid`` of the process that ran it and ``peak_rss_mb`` that process's peak memory so far."""

    name: str
    status: str
    files: list[str] = field(default_factory=list)
    code: str | None = None
    message: str | None = None
    seconds: float | None = None
    worker: str | None = None
    peak_rss_mb: float | None = None

    def as_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"name": self.name, "status": self.status, "files": list(self.files)}
        if self.code is not None:
            doc["error"] = {"code": self.code, "message": self.message or ""}
        for key in ("seconds", "worker", "peak_rss_mb"):
            if getattr(self, key) is not None:
                doc[key] = getattr(self, key)
        return doc


@dataclass
class BatchReport:
    """The whole batch: one :class:`PairOutcome` per pair (input order), whether it was cancelled (``interrupted``:
    by Ctrl+C), the workers."""

    out_dir: Path
    outcomes: list[PairOutcome]
    cancelled: bool = False
    interrupted: bool = False
    seconds: float = 0.0
    workers: int = 0
    scheduler: str | None = None
    products: tuple[str, ...] = DEFAULT_PRODUCTS

    def count(self, status: str) -> int:
        return sum(1 for o in self.outcomes if o.status == status)

    @property
    def ok(self) -> bool:
        """Every pair done or skipped."""
        return not self.cancelled and all(o.status in (DONE, SKIPPED) for o in self.outcomes)

    def progress(self) -> BatchProgress:
        return BatchProgress(len(self.outcomes), self.count(DONE), self.count(SKIPPED), self.count(FAILED),
                             self.seconds)

    def peak_rss_mb_per_worker(self) -> dict[str, float]:
        """The largest peak memory reported by each worker process (MB)."""
        peaks: dict[str, float] = {}
        for o in self.outcomes:
            if o.worker and o.peak_rss_mb is not None:
                peaks[o.worker] = max(peaks.get(o.worker, 0.0), o.peak_rss_mb)
        return peaks


# ---------------------------------------------------------------------------------------------------------------
# the task (runs on a worker)
# ---------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PairTask:
    """Everything one task needs (sent to the worker): the products of ``inputs`` into ``out_dir`` —
    ``apdesk export``'s with ``options``, ``apdesk dense``'s with ``dense`` (either may be ``None``); ``encoders``:
    the image-encoding threads of the pair's output set (:data:`LOCAL_ENCODERS` on the local workers, else 0)."""

    name: str
    inputs: ExportInputs
    options: ExportOptions | None
    out_dir: str
    cancel_flag: str
    opencv_threads: int | None = None
    dense: DenseOptions | None = None
    encoders: int = 0


def _cancel_check(flag: Path) -> Callable[[], bool]:
    """``cancelled()`` for the export: has the batch's cancel flag appeared? (looked at every 0.2 s at most)."""
    state = {"at": 0.0, "set": False}

    def cancelled() -> bool:
        now = time.monotonic()
        if not state["set"] and now - state["at"] >= CANCEL_CHECK_INTERVAL_S:
            state["at"], state["set"] = now, flag.exists()
        return state["set"]

    return cancelled


def _peak_rss_mb() -> float:
    """This process's peak resident memory (MB; Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


#: Image encoders of each task's output set (:class:`~apdesk.export.writer.OutputSet` ``encoders``) on the local
#: workers: an image is encoded while the task makes the next one, so the last pairs of a batch use the cores the
#: finished workers leave idle, and a worker's fsync waits are filled. The bytes are the same.
LOCAL_ENCODERS = 2


def make_pair_products(inputs: ExportInputs, export: ExportOptions | None, dense: DenseOptions | None,
                       out_dir: Path, *, cancelled: Callable[[], bool] | None = None,
                       encoders: int = 0) -> list[Path]:
    """One pair's products in ``out_dir``: exactly ``apdesk dense PROJECT --out out_dir`` (``dense``) and
    ``apdesk export PROJECT --out out_dir`` (``export``); the files written (dense first).

    The same steps as :func:`apdesk.export.dense.run_dense` and :func:`apdesk.export.pipeline.run_export`
    (guards, then the plans — every refusal of either — before anything is written), then the products are
    written into one :class:`~apdesk.export.writer.OutputSet` of ``out_dir`` (with ``encoders`` image-encoding
    threads) and *one* journaled commit makes all of them visible: the pair has all its products or none of
    this run's, whatever fails, is cancelled or is killed (a worker killed mid-commit: the next export or the
    batch's clean-up completes or undoes that one commit, :func:`apdesk.export.writer.recover_output_directory`).
    """
    if export is None and dense is None:
        raise BatchError("bad_arguments", "no product to make")
    if dense is not None:
        dense.check()
        check_output_dir(out_dir, inputs, dense)
    if export is not None:
        check_output_dir(out_dir, inputs, export)
    sizes = image_size(Path(inputs.left_image)), image_size(Path(inputs.right_image))
    pair = plan_export(inputs, export, sizes) if export is not None else None
    dense_plan = plan_dense(inputs, dense, sizes) if dense is not None else None
    with OutputSet(Path(out_dir).expanduser(), encoders=encoders) as outputs:
        dense_files = export_files = []
        if dense is not None:
            dense_files, _summary = write_dense(dense_plan, inputs, dense, out_dir, sizes, load_image,
                                                cancelled=cancelled, outputs=outputs)
        if export is not None:
            export_files = write_export(pair, inputs, export, out_dir, sizes, load_image, cancelled=cancelled,
                                        outputs=outputs)
        committed = outputs.commit([p.name for p in dense_files + export_files])
    by_name = {p.name: p for p in committed}
    return [by_name[p.name] for p in dense_files + export_files]  # dense first, as the manifest lists them


def export_pair(task: PairTask) -> dict[str, Any]:
    """One pair's products on a worker (:func:`make_pair_products`); returns the outcome as a dict.

    Bad input is an outcome (``failed`` with the export's error code), never an exception: Dask retries only what
    killed its worker. A bug is ``internal_error`` with the log written on the worker.
    """
    start = time.perf_counter()
    flag = Path(task.cancel_flag)
    outcome: dict[str, Any] = {"name": task.name}
    if task.opencv_threads:
        import cv2

        cv2.setNumThreads(task.opencv_threads)
    try:
        if flag.exists():
            raise ExportCancelled("batch cancelled")
        written = make_pair_products(task.inputs, task.options, task.dense, Path(task.out_dir),
                                     cancelled=_cancel_check(flag), encoders=task.encoders)
        outcome.update(status=DONE, files=[str(p) for p in written])
    except ExportCancelled:
        outcome.update(status=CANCELLED)
    except ApdeskError as exc:  # bad input: the code and message of apdesk export
        outcome.update(status=FAILED, code=exc.code, message=exc.message)
    except ValueError as exc:  # as apdesk export: an image too large for the resampler, a non-finite number
        outcome.update(status=FAILED, code="bad_input", message=str(exc))
    except MemoryError:
        outcome.update(status=FAILED, code="out_of_memory", message="not enough memory to resample these images")
    except OSError as exc:
        where = getattr(exc, "filename", "") or ""
        outcome.update(status=FAILED, code="io_error", message=f"{where}: {exc.strerror or exc}".lstrip(": "))
    except Exception as exc:  # a bug: logged on the worker, reported as one line
        log = write_internal_error_log(exc, ["batch", task.name])
        outcome.update(status=FAILED, code="internal_error",
                       message=f"internal error (a bug in apdesk): {type(exc).__name__}; log: {log}")
    outcome.update(seconds=time.perf_counter() - start, worker=f"{socket.gethostname()}:{os.getpid()}",
                   peak_rss_mb=_peak_rss_mb())
    return outcome


# ---------------------------------------------------------------------------------------------------------------
# the client side
# ---------------------------------------------------------------------------------------------------------------
class _Cluster:
    """The Dask client of a batch: a local cluster it owns, or an existing scheduler's.

    The local cluster is a scheduler in this process and the workers of a :class:`~apdesk.batch.worker_host.
    LocalWorkers` host (the workers forked from one process holding the task code — a fork of this process when
    it is single-threaded, else a new interpreter started early — dead workers replaced); where ``os.fork`` is
    missing, a ``LocalCluster`` of nanny-watched processes. Both with :data:`~apdesk.batch.worker_host.LEAN_CONFIG`.
    """

    def __init__(self, settings: BatchSettings, host: LocalWorkers | None = None):
        self.local = settings.scheduler is None
        self.cluster = None
        self.host = host  # closed with the cluster
        self._config = contextlib.ExitStack()
        if self.local:
            n = settings.workers or default_workers()
            self.workers = n
            self.opencv_threads = opencv_threads_per_worker(n)
            try:
                if n < 1:
                    raise BatchError("bad_arguments", "--workers must be at least 1")
                self._start_local(n)
            except BaseException:
                self.close()
                raise
        else:
            if host is not None:
                host.close()
                self.host = None
            from distributed import Client

            try:
                self.client = Client(settings.scheduler, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BatchError("scheduler_unreachable",
                                 f"no Dask scheduler at {settings.scheduler}: {exc}") from None
            self.workers = len(self.client.scheduler_info().get("workers", {}))
            self.opencv_threads = None  # the workers' own setting

    def _start_local(self, n: int) -> None:
        if self.host is not None and (self.host.workers, self.host.opencv_threads) != (n, self.opencv_threads):
            self.host.close()
            self.host = None
        import dask
        from distributed import Client, LocalCluster

        self._config.enter_context(dask.config.set(LEAN_CONFIG))
        if self.host is None and can_fork_this_process():
            # before the scheduler's threads start: the host is a fork of this process, which holds the task code
            import_task_code()
            self.host = LocalWorkers.forked(n, self.opencv_threads)
        elif self.host is None and forking_available():
            self.host = LocalWorkers(n, self.opencv_threads)  # a new interpreter
        # one thread per process; no memory limit of Dask's own (an export's peak is its images');
        # the scheduler's HTTP server on a free port (its default 8787 may be taken by another cluster)
        self.cluster = LocalCluster(n_workers=0 if self.host else n, threads_per_worker=1, processes=True,
                                    dashboard_address=":0", silence_logs=logging.ERROR, memory_limit=0)
        self.client = Client(self.cluster, set_as_default=False)
        if self.host is None:
            return
        self.host.connect(self.cluster.scheduler_address)
        deadline = time.monotonic() + WORKERS_START_TIMEOUT_S
        while len(self.client.scheduler_info(n_workers=-1).get("workers", {})) < n:
            if not self.host.running():
                raise BatchError("workers_failed", "the batch's worker processes could not start (see the "
                                                   "messages above)")
            if time.monotonic() > deadline:
                raise BatchError("workers_failed", f"the batch's {n} worker processes did not start within "
                                                   f"{WORKERS_START_TIMEOUT_S:g} s")
            time.sleep(0.02)

    def close(self) -> None:
        """The client first (the scheduler forgets every task: a worker leaving while the client still held its
        results would have them computed again, i.e. a pair exported again on a worker being stopped), then the
        workers (they leave while the scheduler still listens), then the scheduler."""
        try:
            if getattr(self, "client", None) is not None:
                self.client.close()
        finally:
            try:
                if self.host is not None:
                    self.host.close()
            finally:
                try:
                    if self.cluster is not None:
                        self.cluster.close()
                finally:
                    self._config.close()


def _check_out_dir(out_dir: Path, settings: BatchSettings) -> None:
    if not str(out_dir).strip():
        raise BatchError("bad_arguments", "the output folder is empty; name one")
    if out_dir.exists() and not out_dir.is_dir():
        raise BatchError("bad_output", f"{out_dir}: exists and is not a directory")
    if is_protected(out_dir, settings.protected_dirs):
        raise BatchError("protected_output", f"{out_dir} belongs to apdesk's own files (the bundled demo data or "
                                             "the program); choose another output folder")


def _outcome_of_future(future: Any, name: str) -> PairOutcome:
    """The outcome of a finished task: its dict, or why Dask gave it up (its workers kept dying)."""
    if future.status == "finished":
        return PairOutcome(**future.result())
    if future.status == "cancelled":
        return PairOutcome(name, CANCELLED)
    exc = future.exception()
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        return PairOutcome(name, FAILED, code="worker_died",
                           message="the workers running this pair died each time it was tried")
    return PairOutcome(name, FAILED, code="task_failed", message=f"{type(exc).__name__}: {exc}")


def _clean_unfinished(out_dir: Path, names: Sequence[str], existed: set[str]) -> None:
    """Recover the folders of pairs that did not finish; remove the ones this batch made that are empty."""
    for name in names:
        folder = out_dir / name
        if not folder.is_dir():
            continue
        recover_output_directory(folder, wait=5.0)
        if name not in existed:
            try:
                folder.rmdir()  # only when empty
            except OSError:
                pass


def run_batch(jobs: Sequence[PairJob], out_dir: str | os.PathLike, settings: BatchSettings = BatchSettings(), *,
              on_progress: Callable[[BatchProgress], None] | None = None,
              cancel: threading.Event | None = None, local_workers: LocalWorkers | None = None) -> BatchReport:
    """Make the products of every pair of ``jobs`` in ``DIR/<name>/`` (see the module docstring).

    Parameters
    ----------
    jobs : sequence of PairJob
        The pairs (names unique).
    out_dir : path-like
        ``DIR``; created when missing. Holds ``batch_manifest.json`` and one folder per pair.
    settings : BatchSettings
        Products, workers or scheduler, protected folders.
    on_progress : callable(BatchProgress), optional
        Called (in this thread) once the skipped pairs are known and after every finished pair.
    cancel : threading.Event, optional
        Set (from another thread) to cancel; Ctrl+C in this thread cancels too (``report.interrupted``).
    local_workers : LocalWorkers, optional
        The host of the local workers, started by the caller before its own imports
        (:func:`apdesk.batch.worker_host.start_local_workers`); the batch uses it (or, for other settings, a new
        one) and closes it in any case.

    Returns
    -------
    BatchReport
        ``ok`` when every pair is done or skipped; ``cancelled`` when it was cancelled (unfinished pairs
        ``cancelled``, none of them partial).

    Raises
    ------
    BatchError
        The batch cannot start (a protected or bad output folder, an unreachable scheduler, a broken manifest).
    """
    try:
        return _run_batch(jobs, out_dir, settings, on_progress, cancel, local_workers)
    finally:
        if local_workers is not None:
            local_workers.close()  # nothing more when the cluster closed it


def _run_batch(jobs: Sequence[PairJob], out_dir: str | os.PathLike, settings: BatchSettings,
               on_progress: Callable[[BatchProgress], None] | None, cancel: threading.Event | None,
               local_workers: LocalWorkers | None) -> BatchReport:
    out_dir = Path(out_dir).expanduser().absolute()
    _check_out_dir(out_dir, settings)
    options = export_options_for(settings.products, settings.protected_dirs)
    dense = dense_options_for(settings.products, settings.protected_dirs)
    manifest = Manifest.load(out_dir)
    outcomes: dict[str, PairOutcome] = {}
    keys: dict[str, str | None] = {}
    to_run: list[PairJob] = []
    for job in jobs:
        if job.inputs is None:
            error = job.error or BatchError("bad_input", "the pair could not be read")
            outcomes[job.name] = PairOutcome(job.name, FAILED, code=error.code, message=error.message)
            manifest.record_failed(job.name, None, error.code, error.message)
            continue
        key = pair_key(job.inputs, options, (manifest.image_sha256(Path(job.inputs.left_image)),
                                             manifest.image_sha256(Path(job.inputs.right_image))), dense)
        keys[job.name] = key
        if manifest.is_done(job.name, key):
            outcomes[job.name] = PairOutcome(job.name, SKIPPED, files=list(manifest.pairs[job.name]["files"]))
        else:
            to_run.append(job)
    report = BatchReport(out_dir, [], products=tuple(settings.products), scheduler=settings.scheduler)
    logger.info("batch of %d pairs into %s (%s): %d to run, %d done before", len(jobs), out_dir,
                ", ".join(settings.products), len(to_run), sum(o.status == SKIPPED for o in outcomes.values()))
    start = time.perf_counter()

    def emit(last: str = "") -> None:
        if on_progress is not None:
            counts = [o.status for o in outcomes.values()]
            on_progress(BatchProgress(len(jobs), counts.count(DONE), counts.count(SKIPPED), counts.count(FAILED),
                                      time.perf_counter() - start, last))

    emit("starting the workers" if to_run else "")
    stopped: str | None = None
    if to_run:
        out_dir.mkdir(parents=True, exist_ok=True)
        manifest.save()
        existed = {job.name for job in to_run if (out_dir / job.name).exists()}
        flag = out_dir / f".apdesk-batch-cancel-{os.getpid()}-{secrets.token_hex(4)}"
        cluster = _Cluster(settings, local_workers)
        report.workers = cluster.workers
        start = time.perf_counter()
        try:
            with cluster.client.as_current():  # distributed.wait looks the client up
                stopped = _run_tasks(cluster, to_run, out_dir, options, dense, flag, manifest, keys, outcomes,
                                     emit, cancel)
        finally:
            try:
                cluster.close()
            finally:
                _clean_unfinished(out_dir, [j.name for j in to_run if outcomes.get(j.name, None) is None
                                            or outcomes[j.name].status != DONE], existed)
                flag.unlink(missing_ok=True)
                manifest.save()
    for job in jobs:
        report.outcomes.append(outcomes.get(job.name) or PairOutcome(job.name, CANCELLED))
    report.interrupted = stopped == "interrupted"
    report.cancelled = stopped is not None or any(o.status == CANCELLED for o in report.outcomes)
    report.seconds = time.perf_counter() - start
    logger.info("batch %s after %.1f s: %d done, %d skipped, %d failed (%d workers)",
                "cancelled" if report.cancelled else "finished", report.seconds, report.count(DONE),
                report.count(SKIPPED), report.count(FAILED), report.workers)
    emit("cancelled" if report.cancelled else "finished")
    return report


def pair_pixels(job: PairJob) -> int:
    """The pixels of a pair's two photographs (from their headers; 0 when one cannot be read): the measure of its
    task's time, which is mostly resampling and PNG-encoding images of about the photographs' size."""
    if job.inputs is None:
        return 0
    total = 0
    for path in (job.inputs.left_image, job.inputs.right_image):
        try:
            width, height = image_size(Path(path))
        except (ApdeskError, OSError, ValueError):  # the task reports it (and fails at once)
            return 0
        total += width * height
    return total


def largest_first(jobs: Sequence[PairJob]) -> list[PairJob]:
    """The order in which the tasks are given to the workers: the largest pairs first (:func:`pair_pixels`; equal
    ones in their list order) — the longest-processing-time rule, so that no large pair is left for last while
    the other workers stand idle."""
    return sorted(jobs, key=lambda job: -pair_pixels(job))


def _run_tasks(cluster: _Cluster, to_run: Sequence[PairJob], out_dir: Path, options: ExportOptions | None,
               dense: DenseOptions | None, flag: Path, manifest: Manifest, keys: dict[str, str | None],
               outcomes: dict[str, PairOutcome], emit: Callable[[str], None],
               cancel: threading.Event | None) -> str | None:
    """Submit one task per pair and collect the outcomes; ``"cancelled"`` (``cancel`` set), ``"interrupted"``
    (Ctrl+C) or ``None`` when every task finished."""
    from distributed import wait

    token = secrets.token_hex(4)
    futures: dict[Any, str] = {}
    pending: set[Any] = set()
    interrupted = cancelled = False
    try:
        for index, job in enumerate(largest_first(to_run)):
            task = PairTask(job.name, job.inputs, options, str(out_dir / job.name), str(flag),
                            cluster.opencv_threads, dense, LOCAL_ENCODERS if cluster.local else 0)
            future = cluster.client.submit(export_pair, task, key=f"apdesk-pair-{token}-{index}", pure=False,
                                           priority=-index)
            futures[future] = job.name
            pending.add(future)
        while pending:
            if cancel is not None and cancel.is_set():
                cancelled = True
                break
            try:
                done, pending = wait(pending, timeout=POLL_INTERVAL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for future in done:
                _record(_outcome_of_future(future, futures[future]), manifest, keys, outcomes, emit)
    except KeyboardInterrupt:
        cancelled = interrupted = True
    if cancelled and pending:
        flag.touch()
        emit("cancelling")
        try:
            finished = wait(pending, timeout=CANCEL_GRACE_S).done
        except (TimeoutError, KeyboardInterrupt):  # a second Ctrl+C: stop waiting
            finished = {f for f in pending if f.done()}
        for future in finished:
            if future.status == "finished":
                _record(_outcome_of_future(future, futures[future]), manifest, keys, outcomes, emit)
    return "interrupted" if interrupted else "cancelled" if cancelled else None


def _record(outcome: PairOutcome, manifest: Manifest, keys: dict[str, str | None],
            outcomes: dict[str, PairOutcome], emit: Callable[[str], None]) -> None:
    """Note one finished pair in the outcomes and the manifest (saved at once) and report it."""
    if outcome.status == CANCELLED:
        return
    outcomes[outcome.name] = outcome
    if outcome.status == DONE:
        manifest.record_done(outcome.name, keys.get(outcome.name), [Path(f) for f in outcome.files])
        outcome.files = [Path(f).name for f in outcome.files]
        emit(f"{outcome.name} done")
    else:
        manifest.record_failed(outcome.name, keys.get(outcome.name), outcome.code or "failed", outcome.message or "")
        emit(f"{outcome.name} failed: {outcome.code}: {outcome.message}")
    manifest.save()


__all__ = ["BatchSettings", "BatchReport", "PairOutcome", "PairTask", "run_batch", "export_pair", "largest_first",
           "pair_pixels",
           "make_pair_products", "default_workers", "DONE", "SKIPPED", "FAILED", "CANCELLED"]
