"""One worker object on its own QThread: the dialogs' long runs (export, dense model) start and end it alike.

The worker has ``run()`` and the signals ``progress(float, str)``, ``finished(...)`` and ``failed(str)``; its
signals reach the dialog's slots queued, on the GUI thread.
"""

from __future__ import annotations

from typing import Any, Callable

from PySide6.QtCore import QObject, QThread


def start_worker(parent: QObject, worker: QObject, on_progress: Callable[..., Any], on_finished: Callable[..., Any],
                 on_failed: Callable[..., Any]) -> QThread:
    """Move ``worker`` to a new thread of ``parent``, connect its signals and start it; returns the thread."""
    thread = QThread(parent)
    worker.moveToThread(thread)
    thread.started.connect(worker.run)
    worker.progress.connect(on_progress)
    worker.finished.connect(on_finished)
    worker.failed.connect(on_failed)
    thread.start()
    return thread


def stop_worker(thread: QThread | None) -> None:
    """End ``thread`` (its worker has returned or was cancelled) and free it."""
    if thread is not None:
        thread.quit()
        thread.wait()
        thread.deleteLater()


def progress_fraction(fraction: float) -> int:
    """A progress fraction as the 0…1000 value of the dialogs' progress bars."""
    return int(round(1000 * max(0.0, min(1.0, fraction))))


def progress_sentence(message: str) -> str:
    """A worker's progress message as the dialogs show it ("writing left_normal.png" → "Writing left_normal.png…")."""
    return message[:1].upper() + message[1:] + "…"
