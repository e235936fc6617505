"""``apdesk batch --scheduler``: a separate ``dask scheduler`` and two ``dask worker`` processes on localhost.

The same files as single-pair ``apdesk export``; broken pairs fail alone; ``kill -9`` of the worker process that
is in the middle of a pair's commit: Dask gives the task to a worker again, the batch finishes, every pair
complete and byte-identical, no partial or hidden file left.

The workers run with ``APDESK_TEST_COMMIT_DELAY`` (every write and commit step of an export announces itself on
the worker's stderr and pauses), so that the kill lands in a chosen step.
"""

from __future__ import annotations

import json
import os
import queue
import socket
import subprocess
import sys
import threading
import time

import psutil
import pytest

from batch_strip import (BROKEN, assert_batch_finishes_whole_despite_kills, assert_same_files, environment, good_list,
                         good_pair_names, hidden_files, run_apdesk, strip_with_references)

#: ``dask scheduler`` / ``dask worker`` of this interpreter's environment.
DASK = [sys.executable, "-m", "dask"]
COMMIT_DELAY = "0.15"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Worker:
    """One ``dask worker`` (a nanny and its worker process) with its stderr read line by line into a queue."""

    def __init__(self, address: str, env: dict[str, str]):
        self.proc = subprocess.Popen(
            [*DASK, "worker", address, "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard", "--memory-limit", "0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        self.lines: queue.Queue[str] = queue.Queue()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.put(line)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(timeout=10)
        self.proc.stderr.close()


@pytest.fixture(scope="module")
def cluster():
    """``dask scheduler`` + 2 ``dask worker`` processes on 127.0.0.1; yields the scheduler's address."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = environment(APDESK_TEST_COMMIT_DELAY=COMMIT_DELAY)
    scheduler = subprocess.Popen(
        [*DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    workers = [_Worker(address, env) for _ in range(2)]
    try:
        from distributed import Client

        with Client(address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=90)
        yield address, workers
    finally:
        for worker in workers:
            worker.stop()
        scheduler.terminate()
        scheduler.wait(timeout=20)


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    return strip_with_references(tmp_path_factory)


def test_scheduler_address_gives_the_files_of_apdesk_export_and_broken_pairs_fail_alone(cluster, strip, tmp_path):
    address, _ = cluster
    list_path, references = strip
    out = tmp_path / "products"
    proc = run_apdesk("batch", str(list_path), "--out", str(out), "--scheduler", address, "--json")
    assert proc.returncode == 2, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["scheduler"] == address and doc["workers"] == 2
    status = {p["name"]: p for p in doc["pairs"]}
    for name in good_pair_names():
        assert status[name]["status"] == "done"
        assert_same_files(references / name, out / name)
    for name, code in BROKEN.items():
        assert status[name]["error"]["code"] == code and not (out / name).exists()
    assert hidden_files(out) == []


def test_kill_9_of_a_worker_in_the_middle_of_a_commit_still_finishes_the_batch(cluster, strip, tmp_path):
    address, workers = cluster
    list_path, references = strip
    good = good_list(list_path, tmp_path)
    for worker in workers:  # forget what earlier tests printed
        while not worker.lines.empty():
            worker.lines.get_nowait()
    out = tmp_path / "products"

    def kill_the_committing_worker(batch: subprocess.Popen) -> list[int]:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            for worker in workers:
                try:
                    line = worker.lines.get(timeout=0.05)
                except queue.Empty:
                    continue
                if line.startswith("apdesk-test-checkpoint journal"):  # this worker is committing a pair
                    pids = [p.pid for p in psutil.Process(worker.proc.pid).children(recursive=True)]
                    assert pids, "the nanny has no worker process"
                    for pid in pids:
                        os.kill(pid, 9)
                    return pids
        return []

    assert_batch_finishes_whole_despite_kills([str(good), "--out", str(out), "--scheduler", address], environment(),
                                              kill_the_committing_worker, references, out)
