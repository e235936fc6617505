"""Tools ▸ Batch products…: the products of many pairs on Dask, with the terminal's progress and a Cancel.

A thin caller of :func:`apdesk.batch.engine.run_batch` (``apdesk batch`` is the other): the input (a ``LIST.txt`` of
pair projects or a block project; by default the window's block), the output folder, the products, the workers of
the local cluster or the address of an existing scheduler. Start reads the pairs and runs the batch in a worker
thread; the progress bar and the line under it show what the terminal's bar shows
(:func:`apdesk.batch.progress.progress_counts_text`: done / failed / remaining, pairs per minute), the table each
pair's status and error code. Cancel sets the engine's cancel event: the running exports stop between strips and
no partial pair is left (the engine's guarantee); the dialog says how many pairs were done.

Signals
-------
batch_finished(object)
    The :class:`~apdesk.batch.engine.BatchReport` of a batch that ran (cancelled or not).
batch_failed(str)
    The message of a batch that could not start (a bad list, an unreachable scheduler, ...).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from PySide6.QtCore import QObject, Qt, QThread, Signal, Slot
from PySide6.QtWidgets import (QCheckBox, QDialog, QFileDialog, QFormLayout, QHBoxLayout, QHeaderView, QLabel,
                               QLineEdit, QProgressBar, QPushButton, QSpinBox, QTableWidget, QTableWidgetItem,
                               QVBoxLayout, QWidget)

from apdesk.batch.engine import BatchReport, BatchSettings, default_workers, run_batch
from apdesk.batch.jobs import pair_name, parse_products, read_batch_input
from apdesk.batch.progress import BatchProgress, progress_counts_text
from apdesk.demo.resources import installed_resources
from apdesk.errors import ApdeskError
from apdesk.export.pipeline import is_protected
from apdesk.qt.export_dialog import documents_dir


class _BatchWorker(QObject):
    """Reads the pairs and runs the batch off the GUI thread; reports through signals."""

    started_pairs = Signal(list)  # pair names, in order
    progress = Signal(object)  # BatchProgress
    finished = Signal(object)  # BatchReport
    failed = Signal(str)

    def __init__(self, source: Path, out_dir: Path, settings: BatchSettings, cancel: threading.Event):
        super().__init__()
        self.source, self.out_dir, self.settings, self.cancel = source, out_dir, settings, cancel

    @Slot()
    def run(self) -> None:
        try:
            jobs = read_batch_input(self.source)
            self.started_pairs.emit([job.name for job in jobs])
            report = run_batch(jobs, self.out_dir, self.settings, on_progress=self.progress.emit, cancel=self.cancel)
        except ApdeskError as exc:
            self.failed.emit(exc.message)
        except (OSError, TimeoutError) as exc:  # the cluster could not start (no ports, no processes)
            self.failed.emit(f"the batch could not start: {exc}")
        else:
            self.finished.emit(report)


STATUS_TEXT = {"done": "done", "skipped": "already done", "failed": "failed", "cancelled": "cancelled"}


class BatchDialog(QDialog):
    """The batch dialog (see the module docstring)."""

    batch_finished = Signal(object)
    batch_failed = Signal(str)

    def __init__(self, parent: QWidget | None = None, source: Path | None = None, out_dir: Path | None = None):
        super().__init__(parent)
        self.setWindowTitle("Batch products")
        self.setMinimumWidth(620)
        self.resize(700, 560)
        self._thread: QThread | None = None
        self._worker: _BatchWorker | None = None
        self._cancel = threading.Event()
        self._rows: dict[str, int] = {}
        self.report: BatchReport | None = None
        self._followed = source  # the window's document the fields were filled from
        self._follow_after_run: tuple[Path | None] | None = None

        self.source_edit = QLineEdit(str(source) if source else "")
        self.source_edit.setPlaceholderText("LIST.txt (one pair project per line) or a block project")
        self.out_edit = QLineEdit(str(out_dir) if out_dir else "")
        self.out_edit.setPlaceholderText("output folder: one sub-folder per pair")
        browse_source, browse_out = QPushButton("Browse…"), QPushButton("Browse…")
        browse_source.clicked.connect(self._browse_source)
        browse_out.clicked.connect(self._browse_out)
        self.normal_box = QCheckBox("Normal-case pair")
        self.normal_box.setChecked(True)
        self.normal_box.setToolTip("left_normal and right_normal: the two epipolar images")
        self.anaglyph_box = QCheckBox("Anaglyph")
        self.anaglyph_box.setChecked(True)
        self.side_box = QCheckBox("Side by side")
        self.dense_box = QCheckBox("Dense model")
        self.dense_box.setToolTip("Also what apdesk dense writes: disparity, point cloud and, with 5 or more "
                                  "control points, the surface model")
        self.workers_spin = QSpinBox()
        self.workers_spin.setRange(1, 256)
        self.workers_spin.setValue(default_workers())
        self.scheduler_edit = QLineEdit()
        self.scheduler_edit.setPlaceholderText("empty: worker processes on this computer; or tcp://host:8786")
        self.scheduler_edit.setToolTip("An existing Dask cluster: the photographs must be readable, and the output "
                                       "folder writable, at the same paths by every worker")
        self.scheduler_edit.textChanged.connect(lambda text: self.workers_spin.setEnabled(not text.strip()))

        form = QFormLayout()
        form.addRow("Pairs:", self._row(self.source_edit, browse_source))
        form.addRow("Output folder:", self._row(self.out_edit, browse_out))
        form.addRow("Products:", self._row(self.normal_box, self.anaglyph_box, self.side_box, self.dense_box))
        form.addRow("Workers:", self.workers_spin)
        form.addRow("Scheduler:", self.scheduler_edit)

        self.progress_bar = QProgressBar()
        self.progress_bar.setRange(0, 1)
        self.progress_bar.setValue(0)
        self.status_label = QLabel("")
        self.status_label.setWordWrap(True)
        self.table = QTableWidget(0, 3)
        self.table.setHorizontalHeaderLabels(["Pair", "Status", "Error"])
        self.table.horizontalHeader().setSectionResizeMode(2, QHeaderView.ResizeMode.Stretch)
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)

        self.start_button = QPushButton("Start")
        self.start_button.setDefault(True)
        self.start_button.clicked.connect(self.start)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setEnabled(False)
        self.cancel_button.clicked.connect(self.cancel)
        self.close_button = QPushButton("Close")
        self.close_button.clicked.connect(self.close)
        buttons = QHBoxLayout()
        buttons.addStretch(1)
        for button in (self.start_button, self.cancel_button, self.close_button):
            buttons.addWidget(button)

        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addWidget(self.progress_bar)
        layout.addWidget(self.status_label)
        layout.addWidget(self.table, 1)
        layout.addLayout(buttons)

    @staticmethod
    def _row(*widgets: QWidget) -> QWidget:
        box = QWidget()
        row = QHBoxLayout(box)
        row.setContentsMargins(0, 0, 0, 0)
        for widget in widgets:
            row.addWidget(widget)
        return box

    def _browse_source(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Pairs of the batch", self.source_edit.text(),
                                              "Pair lists or block projects (*.txt *.apdesk.json);;All files (*)")
        if path:
            self.source_edit.setText(path)

    def _browse_out(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Output folder", self.out_edit.text())
        if path:
            self.out_edit.setText(path)

    def follow_document(self, source: Path | None) -> None:
        """The window shows another document: it becomes the input, with its proposed output folder
        (:func:`batch_output_proposed`). Another pair of the same block changes nothing; while a batch runs, the
        fields follow when it ends."""
        if source == self._followed:
            return
        if self.running:
            self._follow_after_run = (source,)
            return
        self._followed = source
        out = batch_output_proposed(source)
        self.source_edit.setText(str(source) if source else "")
        self.out_edit.setText(str(out) if out else "")

    # ---- running -------------------------------------------------------------------------------------------------
    def settings(self) -> BatchSettings:
        """The engine's settings of the dialog's choices (raises :class:`ApdeskError` for a bad choice)."""
        boxes = {"normal": self.normal_box, "anaglyph": self.anaglyph_box, "side-by-side": self.side_box,
                 "dense": self.dense_box}
        chosen = [product for product, box in boxes.items() if box.isChecked()]
        if not chosen:
            raise ApdeskError("bad_arguments", "Tick at least one product.")
        products = parse_products(chosen)
        scheduler = self.scheduler_edit.text().strip() or None
        return BatchSettings(products=products, workers=None if scheduler else self.workers_spin.value(),
                             scheduler=scheduler, protected_dirs=installed_resources())

    @property
    def running(self) -> bool:
        return self._thread is not None

    def start(self) -> None:
        """Read the pairs and run the batch in a worker thread."""
        if self.running:
            return
        source, out = self.source_edit.text().strip(), self.out_edit.text().strip()
        if not source or not out:
            self._show_error("Name the pairs (a LIST.txt or a block project) and an output folder.")
            return
        try:
            settings = self.settings()
        except ApdeskError as exc:
            self._show_error(exc.message)
            return
        self.report = None
        self._cancel = threading.Event()
        self.table.setRowCount(0)
        self._rows = {}
        self.progress_bar.setRange(0, 0)  # busy until the pairs are known
        self.status_label.setText("Reading the pairs and starting the workers…")
        self._thread = QThread(self)
        self._worker = _BatchWorker(Path(source), Path(out), settings, self._cancel)
        self._worker.moveToThread(self._thread)
        self._thread.started.connect(self._worker.run)
        self._worker.started_pairs.connect(self._on_pairs)
        self._worker.progress.connect(self._on_progress)
        self._worker.finished.connect(self._on_finished)
        self._worker.failed.connect(self._on_failed)
        self._set_running(True)
        self._thread.start()

    def cancel(self) -> None:
        """Stop the batch: running pairs stop between strips, none is left partial."""
        if self.running:
            self._cancel.set()
            self.cancel_button.setEnabled(False)
            self.status_label.setText("Cancelling… (the running pairs stop; no partial pair is left)")

    def _set_running(self, running: bool) -> None:
        self.start_button.setEnabled(not running)
        self.cancel_button.setEnabled(running)
        self.close_button.setEnabled(not running)
        for widget in (self.source_edit, self.out_edit, self.normal_box, self.anaglyph_box, self.side_box,
                       self.dense_box, self.scheduler_edit):
            widget.setEnabled(not running)
        self.workers_spin.setEnabled(not running and not self.scheduler_edit.text().strip())

    def _on_pairs(self, names: list[str]) -> None:
        self.progress_bar.setRange(0, max(len(names), 1))
        self.table.setRowCount(len(names))
        for row, name in enumerate(names):
            self._rows[name] = row
            self.table.setItem(row, 0, QTableWidgetItem(name))
            self.table.setItem(row, 1, QTableWidgetItem("waiting"))
            self.table.setItem(row, 2, QTableWidgetItem(""))
        self.table.resizeColumnToContents(0)

    def _on_progress(self, progress: BatchProgress) -> None:
        self.progress_bar.setRange(0, max(progress.total, 1))
        self.progress_bar.setValue(progress.finished)
        last = f" — {progress.last}" if progress.last else ""
        self.status_label.setText(progress_counts_text(progress) + last)

    def _finish_thread(self) -> None:
        if self._thread is not None:
            self._thread.quit()
            self._thread.wait()
            self._thread.deleteLater()
        self._thread = None
        self._worker = None
        self._set_running(False)
        if self._follow_after_run is not None:
            (source,), self._follow_after_run = self._follow_after_run, None
            self.follow_document(source)

    def _on_finished(self, report: BatchReport) -> None:
        self._finish_thread()
        self.report = report
        for outcome in report.outcomes:
            row = self._rows.get(outcome.name)
            if row is None:
                continue
            self.table.setItem(row, 1, QTableWidgetItem(STATUS_TEXT.get(outcome.status, outcome.status)))
            error = f"{outcome.code}: {outcome.message}" if outcome.code else ""
            item = QTableWidgetItem(error)
            item.setToolTip(error)
            self.table.setItem(row, 2, item)
        progress = report.progress()
        self.progress_bar.setRange(0, max(progress.total, 1))
        self.progress_bar.setValue(progress.finished)
        if report.cancelled:
            head = "Cancelled — no partial pair left. "
        elif report.ok:
            head = "All pairs done. "
        else:
            head = f"{progress.failed} pair(s) failed (see the table). "
        self.status_label.setText(head + progress_counts_text(progress) + f" — {report.out_dir}")
        self.batch_finished.emit(report)

    def _on_failed(self, message: str) -> None:
        self._finish_thread()
        self.progress_bar.setRange(0, 1)
        self.progress_bar.setValue(0)
        self._show_error(message)
        self.batch_failed.emit(message)

    def _show_error(self, message: str) -> None:
        self.status_label.setText(f"<span style='color:#c0392b'>{message}</span>")

    def closeEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        if self.running:  # never leave a batch running behind a closed dialog
            self.cancel()
            event.ignore()
            return
        super().closeEvent(event)


def batch_output_proposed(source: Path | None) -> Path | None:
    """The output folder proposed for the input ``source``: ``batch`` beside it, unless that lies in apdesk's
    bundled data or code, which no export writes into (the export guard's rule,
    :func:`apdesk.export.pipeline.is_protected`) — then ``<name>-batch`` in the user's Documents."""
    if source is None:
        return None
    if not is_protected(source.parent):
        return source.parent / "batch"
    return documents_dir() / f"{pair_name(source)}-batch"


def window_document_path(main_window: Any) -> Path | None:
    """The file of the window's document (its block project, or its pair project); ``None`` when untitled."""
    path = getattr(getattr(main_window, "document", None), "path", None) or \
        getattr(getattr(main_window, "project", None), "path", None)
    return Path(path) if path else None


def open_batch_dialog(main_window: Any) -> BatchDialog:
    """Open (or raise) the batch dialog of ``main_window``; the window's document is the default input, and the
    dialog follows it when another project or block is opened (:meth:`BatchDialog.follow_document`)."""
    dialog = getattr(main_window, "_batch_dialog", None)
    if dialog is None:
        source = window_document_path(main_window)
        dialog = BatchDialog(main_window, source, batch_output_proposed(source))
        main_window._batch_dialog = dialog
        workspace = getattr(main_window, "workspace", None)
        if workspace is not None:
            workspace.events.project_changed.connect(
                lambda _project: dialog.follow_document(window_document_path(main_window)))
    dialog.show()
    dialog.raise_()
    dialog.activateWindow()
    return dialog
