"""The normal-case export dialog: choices, preview (pair and anaglyph), progress bar and Cancel.

:func:`open_export_dialog` is what the main window calls (lazily). The dialog takes the window's project and its
current solution (or solves the project itself), computes the verified normal-case pair whenever a choice
changes (milliseconds), shows reduced previews in a :class:`~apdesk.qt.stereo_view.StereoView`, and runs the
export itself in a worker thread with a cancel flag that the resampler checks between strips. A pair that fails
its verification (vertical parallax, folding) is shown as an error and cannot be exported.

Signals
-------
export_finished(list)
    Paths written, after a successful export.
preview_ready()
    The preview of the current choices is shown (computed in the thread pool).
export_failed(str)
    Message of a failed or cancelled export.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from PySide6.QtCore import QObject, QRunnable, Qt, QThread, QThreadPool, Signal, Slot
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QFileDialog, QFormLayout, QHBoxLayout, QLabel,
                               QLineEdit, QMessageBox, QProgressBar, QPushButton, QVBoxLayout, QWidget)

from apdesk.export.normal_case_pair import NormalCasePair, normal_case_pair_from_solution
from apdesk.export.resample import ExportCancelled, preview_image
from apdesk.export.writer import ExportError, export_normal_case_pair
from apdesk.qt.stereo_view import StereoView

#: Previews are skipped for inputs above this many pixels (they would be loaded in the GUI thread).
PREVIEW_MAX_PIXELS = 80_000_000
PREVIEW_SIDE = 900


class _ExportWorker(QObject):
    progress = Signal(float, str)
    finished = Signal(list)
    failed = Signal(str)

    def __init__(self, pair: NormalCasePair, out_dir: Path, left: Path, right: Path, options: dict[str, Any],
                 cancel: threading.Event):
        super().__init__()
        self.pair, self.out_dir, self.left, self.right = pair, out_dir, left, right
        self.options, self.cancel = options, cancel

    @Slot()
    def run(self) -> None:
        from apdesk.io.errors import FormatError
        from apdesk.io.images import load_image

        try:
            written = export_normal_case_pair(
                self.pair, self.out_dir, lambda: load_image(self.left), lambda: load_image(self.right),
                progress=lambda f, m: self.progress.emit(float(f), str(m)), cancelled=self.cancel.is_set,
                extra_json={"inputs": {"left": str(self.left), "right": str(self.right)}}, **self.options)
        except ExportCancelled:
            self.failed.emit("Export cancelled; nothing was written.")
        except (ExportError, FormatError) as exc:
            self.failed.emit(f"Export failed: {exc.message}")
        except (OSError, MemoryError, ValueError) as exc:
            self.failed.emit(f"Export failed: {exc}")
        else:
            self.finished.emit([str(p) for p in written])


class _PreviewSignals(QObject):
    done = Signal(int, object)


class _PreviewTask(QRunnable):
    """Load both images (unless cached) and warp reduced previews; reports ``(generation, result)``."""

    def __init__(self, generation: int, pair: NormalCasePair, paths: dict[str, Path], cached: dict[str, Any]):
        super().__init__()
        self.generation, self.pair, self.paths, self.cached = generation, pair, paths, cached
        self.signals = _PreviewSignals()

    def run(self) -> None:
        from apdesk.io.errors import FormatError
        from apdesk.io.images import load_image

        try:
            images, previews = {}, {}
            for side, H in (("left", self.pair.H_left), ("right", self.pair.H_right)):
                image = self.cached.get(side)
                if image is None:
                    image = load_image(self.paths[side])
                images[side] = (image, self.paths[side])
                previews[side], _ = preview_image(image, H, self.pair.output_size, PREVIEW_SIDE)
            self.signals.done.emit(self.generation, (images, previews))
        except FormatError as exc:
            self.signals.done.emit(self.generation, exc.message)
        except (ValueError, MemoryError, OSError) as exc:
            self.signals.done.emit(self.generation, f"no preview: {exc}")


class ExportDialog(QDialog):
    """Choices, verification figures, preview and the export with progress and Cancel."""

    export_finished = Signal(list)
    export_failed = Signal(str)
    preview_ready = Signal()

    def __init__(self, project: Any, solution: Any = None, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle("Export normal-case pair")
        self.project = project
        self.solution = solution
        self.pair: NormalCasePair | None = None
        self._images: dict[str, Any] = {}
        self._thread: QThread | None = None
        self._worker: _ExportWorker | None = None
        self._cancel = threading.Event()
        self._preview_generation = 0

        self.out_edit = QLineEdit(self._default_out_dir())
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        out_row = QHBoxLayout()
        out_row.addWidget(self.out_edit, 1)
        out_row.addWidget(browse)
        self.method_box = self._combo([("3.3 direct from Z", "3.3"), ("3.2 via relative orientation", "3.2")])
        self.format_box = self._combo([("PNG", "png"), ("TIFF", "tif")])
        self.interp_box = self._combo([("linear", "linear"), ("cubic", "cubic"), ("Lanczos", "lanczos")])
        self.frame_box = self._combo([("whole images", "full"), ("common overlap", "overlap")])
        self.correction_check = QCheckBox("minimise projective distortion (turn the plane about the base)")
        self.correction_check.setChecked(True)
        self.sbs_check = QCheckBox("also write a side-by-side image")
        self.homographies_check = QCheckBox("homographies only (normal_case.json)")
        for w in (self.method_box, self.frame_box):
            w.currentIndexChanged.connect(self.recompute)
        self.correction_check.toggled.connect(self.recompute)

        form = QFormLayout()
        form.addRow("Output folder:", out_row)
        form.addRow("Normal case:", self.method_box)
        form.addRow("Format:", self.format_box)
        form.addRow("Interpolation:", self.interp_box)
        form.addRow("Canvas:", self.frame_box)
        form.addRow("", self.correction_check)
        form.addRow("", self.sbs_check)
        form.addRow("", self.homographies_check)

        self.status = QLabel("")
        self.status.setWordWrap(True)
        self.status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.view = StereoView()
        self.view.setMinimumSize(520, 360)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setValue(0)
        self.progress_label = QLabel("")
        self.export_button = QPushButton("Export")
        self.export_button.setDefault(True)
        self.export_button.clicked.connect(self.start_export)
        self.cancel_button = QPushButton("Close")
        self.cancel_button.clicked.connect(self._cancel_or_close)
        buttons = QHBoxLayout()
        buttons.addWidget(self.progress, 1)
        buttons.addWidget(self.export_button)
        buttons.addWidget(self.cancel_button)

        left = QVBoxLayout()
        left.addLayout(form)
        left.addWidget(self.status)
        left.addStretch(1)
        top = QHBoxLayout()
        top.addLayout(left, 0)
        top.addWidget(self.view, 1)
        layout = QVBoxLayout(self)
        layout.addLayout(top, 1)
        layout.addWidget(self.progress_label)
        layout.addLayout(buttons)
        self.resize(1180, 600)
        self.recompute()

    # ---- helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _combo(items: list[tuple[str, str]]) -> QComboBox:
        box = QComboBox()
        for label, value in items:
            box.addItem(label, value)
        return box

    def _default_out_dir(self) -> str:
        base = self.project.path.parent if getattr(self.project, "path", None) else Path.home()
        stem = self.project.path.name.split(".")[0] if getattr(self.project, "path", None) else "untitled"
        return str(Path(base) / f"{stem}_normal_case")

    def _browse(self) -> None:
        d = QFileDialog.getExistingDirectory(self, "Output folder", self.out_edit.text())
        if d:
            self.out_edit.setText(d)

    def options(self) -> dict[str, Any]:
        return {"fmt": self.format_box.currentData(), "interpolation": self.interp_box.currentData(),
                "with_side_by_side": self.sbs_check.isChecked(),
                "homographies_only": self.homographies_check.isChecked()}

    def _image_paths(self) -> tuple[Path | None, Path | None]:
        images = getattr(self.project, "images", {}) or {}
        return images.get("left"), images.get("right")

    def _set_status(self, text: str, error: bool = False) -> None:
        self.status.setStyleSheet("color: #b71c1c;" if error else "")
        self.status.setText(text)

    # ---- the pair ----------------------------------------------------------------------------------
    @Slot()
    def recompute(self) -> None:
        """Recompute the verified pair for the current choices and refresh figures and preview."""
        from apdesk.io.errors import FormatError
        from apdesk.io.images import image_size

        self.pair = None
        self.export_button.setEnabled(False)
        left, right = self._image_paths()
        if left is None or right is None:
            self._set_status("Both images must be loaded before exporting.", error=True)
            self.view.clear()
            return
        try:
            sizes = image_size(left), image_size(right)
        except FormatError as exc:
            self._set_status(exc.message, error=True)
            self.view.clear()
            return
        solution = self.solution
        if not solution:
            from apdesk.project.solve import solve_project

            solution = self.solution = solve_project(self.project)
        pair = normal_case_pair_from_solution(
            solution, self.project.points, sizes[0], sizes[1], method=self.method_box.currentData(),
            frame=self.frame_box.currentData(), projective_correction=self.correction_check.isChecked())
        self.pair = pair
        if not pair:
            self._set_status(f"No export: {pair.error_message}", error=True)
            self.view.clear(pair.error_code or "")
            return
        vp, d = pair.vertical_parallax_px, pair.distortion
        self._set_status(
            f"Output {pair.output_size[0]} × {pair.output_size[1]} px, method {pair.method}.\n"
            f"Vertical parallax of {len(pair.points)} points: {vp['rms']:.3f} px rms, {vp['max']:.3f} px max.\n"
            f"Horizontal parallax {pair.horizontal_parallax_px['min']:+.1f} … "
            f"{pair.horizontal_parallax_px['max']:+.1f} px (median 0).\n"
            f"Distortion left/right: {d['left']['orthogonality_deg']:.1f}° / {d['right']['orthogonality_deg']:.1f}°,"
            f" scale varies ×{d['left']['weight_ratio']:.2f} / ×{d['right']['weight_ratio']:.2f}.")
        self.export_button.setEnabled(True)
        self._update_preview(left, right, sizes)

    def _update_preview(self, left: Path, right: Path, sizes: tuple[tuple[int, int], tuple[int, int]]) -> None:
        """Compute the reduced previews in the thread pool (loading a scan can take seconds)."""
        if max(w * h for w, h in sizes) > PREVIEW_MAX_PIXELS:
            self.view.clear("preview skipped for very large images")
            return
        self._preview_generation += 1
        cached = {side: self._images.get(side) if self._images.get(f"{side}_path") == path else None
                  for side, path in (("left", left), ("right", right))}
        task = _PreviewTask(self._preview_generation, self.pair, {"left": left, "right": right}, cached)
        task.signals.done.connect(self._on_preview)
        self.view.info.setText("computing the preview…")
        QThreadPool.globalInstance().start(task)

    @Slot(int, object)
    def _on_preview(self, generation: int, result: object) -> None:
        if generation != self._preview_generation or self.pair is None or not self.pair:
            return  # a newer choice is on its way
        if isinstance(result, str):
            self.view.clear(result)
            return
        images, previews = result
        for side in ("left", "right"):
            self._images[side], self._images[f"{side}_path"] = images[side]
        self.view.set_pair(previews["left"], previews["right"], self.pair.output_size, self.pair.points)
        self.preview_ready.emit()

    # ---- export ------------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._thread is not None

    @Slot()
    def start_export(self) -> None:
        if self.pair is None or not self.pair or self.running:
            return
        out_dir = Path(self.out_edit.text()).expanduser()
        if not self.out_edit.text().strip():
            self._set_status("Choose an output folder.", error=True)
            return
        left, right = self._image_paths()
        self._cancel.clear()
        self._thread = QThread(self)
        self._worker = _ExportWorker(self.pair, out_dir, left, right, self.options(), self._cancel)
        self._worker.moveToThread(self._thread)
        self._thread.started.connect(self._worker.run)
        self._worker.progress.connect(self._on_progress)
        self._worker.finished.connect(self._on_finished)
        self._worker.failed.connect(self._on_failed)
        self.export_button.setEnabled(False)
        self.cancel_button.setText("Cancel")
        self.progress.setValue(0)
        self._thread.start()

    def cancel_export(self) -> None:
        self._cancel.set()

    @Slot(float, str)
    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(int(round(1000 * max(0.0, min(1.0, fraction)))))
        self.progress_label.setText(message)

    def _stop_thread(self) -> None:
        if self._thread is not None:
            self._thread.quit()
            self._thread.wait()
            self._thread.deleteLater()
        self._thread, self._worker = None, None
        self.export_button.setEnabled(bool(self.pair))
        self.cancel_button.setText("Close")

    @Slot(list)
    def _on_finished(self, written: list) -> None:
        self._stop_thread()
        self.progress.setValue(1000)
        self.progress_label.setText(f"Wrote {len(written)} files to {Path(written[0]).parent if written else ''}")
        self.export_finished.emit(written)

    @Slot(str)
    def _on_failed(self, message: str) -> None:
        self._stop_thread()
        self.progress.setValue(0)
        self.progress_label.setText(message)
        self.export_failed.emit(message)

    def _cancel_or_close(self) -> None:
        if self.running:
            self.cancel_export()
        else:
            self.close()

    def closeEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        if self.running:
            self.cancel_export()
            if self._thread is not None:
                self._thread.quit()
                self._thread.wait()
        super().closeEvent(event)


def open_export_dialog(main_window: Any) -> ExportDialog | None:
    """Open (or raise) the export dialog for ``main_window.project`` with ``main_window.solution``."""
    project = getattr(main_window, "project", None)
    if project is None:
        QMessageBox.information(main_window, "Export normal case", "Open a project first.")
        return None
    dialog = getattr(main_window, "_export_dialog", None)
    if dialog is not None and dialog.project is project and dialog.isVisible():
        dialog.solution = getattr(main_window, "solution", None)
        dialog.recompute()
        dialog.raise_()
        return dialog
    dialog = ExportDialog(project, getattr(main_window, "solution", None), main_window)
    dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose, False)
    main_window._export_dialog = dialog
    dialog.show()
    return dialog
