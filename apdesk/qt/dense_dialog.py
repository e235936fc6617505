"""Tools ▸ Dense model…: dense disparity, point cloud and surface model of the project, off the GUI thread.

A thin caller of :func:`apdesk.export.dense.run_dense` (the one path ``apdesk dense`` takes): the dialog collects
the output folder, the cell size and the pixel limit, runs the job in a worker thread with progress and Cancel
(cancelling leaves nothing new behind), and then shows what was written — read back from the folder by
:func:`apdesk.export.dense.load_dense_products` — as the colour-mapped disparity or the hillshade of the surface
model. Hovering reads the point under the cursor: the parallax and the model or object coordinates of a
disparity pixel (``dense.json``'s matrix), or X, Y, Z of a surface-model cell.

Signals
-------
DenseDialog.dense_finished(list)
    The paths written.
DenseDialog.dense_failed(str)
    The sentence shown (a refusal, a cancel, a failure).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, QThread, Signal, Slot
from PySide6.QtWidgets import (QComboBox, QDialog, QDoubleSpinBox, QFileDialog, QFormLayout, QHBoxLayout, QLabel,
                               QLineEdit, QMessageBox, QProgressBar, QPushButton, QSpinBox, QVBoxLayout, QWidget)

from apdesk.errors import ApdeskError
from apdesk.export.dense import DenseOptions, DenseProducts, load_dense_products, preview_of_disparity, run_dense
from apdesk.export.pipeline import ExportInputs, ExportRefused, check_output_dir, refusal_sentence
from apdesk.export.resample import ExportCancelled
from apdesk.qt.worker_thread import progress_fraction, progress_sentence, start_worker, stop_worker
from apdesk.qt.export_dialog import default_output_dir, project_stem
from apdesk.qt.image_pane import set_pixel_rect
from apdesk.qt.window_layout import resize_within_screen

VIEW_DISPARITY, VIEW_HILLSHADE = "Disparity", "Hillshade"


def default_dense_dir(project: Any) -> Path:
    """``<where the normal-case export would go>/<name>_dense``: beside the project, else in Documents/apdesk."""
    return default_output_dir(project).parent / f"{project_stem(project)}_dense"


class _DenseWorker(QObject):
    """Runs :func:`run_dense` in a thread; reports progress, the files written or the failure sentence."""

    progress = Signal(float, str)
    finished = Signal(list)
    failed = Signal(str)

    def __init__(self, inputs: ExportInputs, options: DenseOptions, out_dir: Path, solution: Any,
                 cancel: threading.Event):
        super().__init__()
        self.inputs, self.options, self.out_dir, self.solution, self.cancel = inputs, options, out_dir, solution, cancel

    def _emit(self, signal: Any, *args: Any) -> None:
        try:
            signal.emit(*args)
        except RuntimeError:  # the dialog is gone: nobody is left to show it
            pass

    @Slot()
    def run(self) -> None:
        from apdesk.io.images import image_size, load_image

        try:
            result = run_dense(self.inputs, self.options, self.out_dir, image_size=image_size, load_image=load_image,
                               solution=self.solution, cancelled=self.cancel.is_set,
                               progress=lambda f, m: self._emit(self.progress, float(f), str(m)))
        except ExportRefused as exc:
            self._emit(self.failed, refusal_sentence(exc.message).replace("No export", "No dense model", 1))
        except ExportCancelled:
            self._emit(self.failed, "Dense model cancelled; nothing was written.")
        except ApdeskError as exc:
            self._emit(self.failed, f"Dense model failed: {exc.message}")
        except (OSError, MemoryError, ValueError) as exc:
            self._emit(self.failed, f"Dense model failed: {exc}")
        else:
            self._emit(self.finished, [str(p) for p in result.written])


class DenseResultView(QWidget):
    """The disparity (colour-mapped) or the hillshade of a dense run, with a hover read-out.

    View coordinates equal the shown raster's pixels (:func:`apdesk.qt.image_pane.set_pixel_rect`).
    """

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.products: DenseProducts | None = None
        self.view_box = QComboBox()
        self.view_box.addItems([VIEW_DISPARITY])
        self.view_box.currentTextChanged.connect(self._show)
        self.graphics = pg.GraphicsLayoutWidget()
        self.viewbox = self.graphics.addViewBox(invertY=True, lockAspect=True)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.viewbox.addItem(self.image)
        self.readout = QLabel("Run the dense model to see its result here.")
        self.readout.setWordWrap(True)
        top = QHBoxLayout()
        top.addWidget(QLabel("Show:"))
        top.addWidget(self.view_box)
        top.addStretch(1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(top)
        layout.addWidget(self.graphics, 1)
        layout.addWidget(self.readout)
        self.graphics.scene().sigMouseMoved.connect(self._hover)

    def set_products(self, products: DenseProducts) -> None:
        self.products = products
        self.view_box.blockSignals(True)
        self.view_box.clear()
        self.view_box.addItems([VIEW_DISPARITY] + ([VIEW_HILLSHADE] if products.hillshade is not None else []))
        self.view_box.setCurrentText(VIEW_HILLSHADE if products.hillshade is not None else VIEW_DISPARITY)
        self.view_box.blockSignals(False)
        self._show(self.view_box.currentText())
        s = products.summary
        where = "object coordinates" if s["frame"] == "object" else "model coordinates (no 5 control points)"
        self.readout.setText(f"{s['points']} points in {where}; {100 * s['coverage']:.1f} % of the textured overlap"
                             + (f"; surface model cell {s['cell']:g}" if s.get("cell") else "") + ".")

    def _show(self, which: str) -> None:
        if self.products is None:
            return
        if which == VIEW_HILLSHADE and self.products.hillshade is not None:
            data = self.products.hillshade
        else:
            data = preview_of_disparity(np.nan_to_num(self.products.disparity, nan=-9999.0))[0]
        h, w = (self.products.dsm if which == VIEW_HILLSHADE else self.products.disparity).shape
        self.image.setImage(data, levels=(0, 255), autoLevels=False)
        set_pixel_rect(self.image, 0, 0, w, h)
        self.viewbox.autoRange(padding=0.02)

    def reading_at(self, col: float, row: float) -> str:
        """What the read-out says for a raster pixel of the shown view (``""`` outside / no data)."""
        if self.products is None:
            return ""
        if self.view_box.currentText() == VIEW_HILLSHADE:
            cell = self.products.height_at_dsm_pixel(col, row)
            return "" if cell is None else f"X {cell[0]:.3f}  Y {cell[1]:.3f}  height Z {cell[2]:.3f}"
        point = self.products.point_at_disparity_pixel(col, row)
        if point is None:
            return ""
        p = float(self.products.disparity[int(round(row)), int(round(col))])
        names = ("X", "Y", "Z") if self.products.summary["frame"] == "object" else ("ȳ1", "ȳ2", "ȳ3")
        coords = "  ".join(f"{n} {v:.3f}" for n, v in zip(names, point))
        return f"pixel ({int(round(col))}, {int(round(row))})  parallax {p:.2f} px  {coords}"

    def _hover(self, pos: Any) -> None:
        if self.products is None or not self.viewbox.sceneBoundingRect().contains(pos):
            return
        point = self.viewbox.mapSceneToView(pos)
        text = self.reading_at(point.x(), point.y())
        if text:
            self.readout.setText(text)


class DenseDialog(QDialog):
    """Dense model of a project: folder, cell size, pixel limit, Run with progress and Cancel, the result view."""

    dense_finished = Signal(list)
    dense_failed = Signal(str)

    def __init__(self, project: Any, solution: Any = None, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle("Dense model — disparity, point cloud, surface model")
        self.project, self.solution = project, solution
        self._cancel = threading.Event()
        self._thread: QThread | None = None
        self._worker: _DenseWorker | None = None
        self.last_written: list[Path] = []
        self.out_edit = QLineEdit(str(default_dense_dir(project)))
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        out_row = QHBoxLayout()
        out_row.addWidget(self.out_edit, 1)
        out_row.addWidget(browse)
        self.cell_spin = QDoubleSpinBox()
        self.cell_spin.setDecimals(4)
        self.cell_spin.setRange(0.0, 1e6)
        self.cell_spin.setSpecialValueText("from the ground sampling distance")
        self.pixels_spin = QSpinBox()
        self.pixels_spin.setRange(0, 2_000_000_000)
        self.pixels_spin.setSingleStep(1_000_000)
        self.pixels_spin.setSpecialValueText("full resolution")
        form = QFormLayout()
        form.addRow("Output folder:", out_row)
        form.addRow("Surface cell:", self.cell_spin)
        form.addRow("At most pixels:", self.pixels_spin)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setVisible(False)
        self.status = QLabel("")
        self.status.setWordWrap(True)
        self.run_button = QPushButton("Run")
        self.run_button.setDefault(True)
        self.run_button.clicked.connect(self.start)
        self.cancel_button = QPushButton("Close")
        self.cancel_button.clicked.connect(self._cancel_or_close)
        buttons = QHBoxLayout()
        buttons.addWidget(self.progress, 1)
        buttons.addWidget(self.run_button)
        buttons.addWidget(self.cancel_button)
        self.result_view = DenseResultView()
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addWidget(self.result_view, 1)
        layout.addWidget(self.status)
        layout.addLayout(buttons)
        resize_within_screen(self, 760, 640)

    def _browse(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Output folder of the dense model", self.out_edit.text())
        if folder:
            self.out_edit.setText(folder)

    def options(self) -> DenseOptions:
        from apdesk.demo.resources import installed_resources

        cell, pixels = self.cell_spin.value(), self.pixels_spin.value()
        return DenseOptions(cell=cell if cell > 0 else None, max_pixels=pixels if pixels > 0 else None,
                            protected_dirs=installed_resources())

    @property
    def running(self) -> bool:
        return self._thread is not None

    @Slot()
    def start(self) -> None:
        if self.running:
            return
        text = self.out_edit.text().strip()
        if not text:
            self._fail("Choose an output folder.")
            return
        out_dir = Path(text).expanduser()
        try:
            inputs, options = ExportInputs.from_project(self.project), self.options()
            options.check()
            check_output_dir(out_dir, inputs, options)  # before any work (the worker checks again)
        except ExportRefused as exc:
            self._fail(refusal_sentence(exc.message).replace("No export", "No dense model", 1))
            return
        self._cancel.clear()
        self._worker = _DenseWorker(inputs, options, out_dir, self.solution, self._cancel)
        self.run_button.setEnabled(False)
        self.cancel_button.setText("Cancel")
        self.progress.setValue(0)
        self.progress.setVisible(True)
        self.status.setText("Starting…")
        self._thread = start_worker(self, self._worker, self._on_progress, self._on_finished, self._fail)

    def cancel(self) -> None:
        self._cancel.set()
        self.status.setText("Cancelling…")

    @Slot(float, str)
    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(progress_fraction(fraction))
        if not self._cancel.is_set():
            self.status.setText(progress_sentence(message))

    def _stop_thread(self) -> None:
        stop_worker(self._thread)
        self._thread, self._worker = None, None
        self.run_button.setEnabled(True)
        self.cancel_button.setText("Close")

    @Slot(list)
    def _on_finished(self, written: list) -> None:
        self._stop_thread()
        self.progress.setValue(1000)
        self.last_written = [Path(p) for p in written]
        folder = self.last_written[-1].parent
        self.result_view.set_products(load_dense_products(folder))
        self.status.setText(f"Wrote {len(written)} files to {folder}")
        self.status.setToolTip("\n".join(written))
        self.dense_finished.emit(written)

    @Slot(str)
    def _fail(self, message: str) -> None:
        self._stop_thread()
        self.progress.setVisible(False)
        self.status.setText(message)
        self.dense_failed.emit(message)

    def _cancel_or_close(self) -> None:
        if self.running:
            self.cancel()
        else:
            self.close()

    def closeEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        if self.running:
            self.cancel()
            if self._thread is not None:
                self._thread.quit()
                self._thread.wait()
        super().closeEvent(event)


def open_dense_dialog(main_window: Any) -> DenseDialog | None:
    """Open (or raise) Tools ▸ Dense model… for ``main_window.project`` with its current solution."""
    project = getattr(main_window, "project", None)
    if project is None:
        QMessageBox.information(main_window, "Dense model", "Open a project first.")
        return None
    dialog = getattr(main_window, "dense_dialog", None)
    if dialog is not None and dialog.project is not project:
        dialog.close()
        dialog.deleteLater()
        dialog = None
    if dialog is None:
        dialog = DenseDialog(project, getattr(main_window, "solution", None), main_window)
        main_window.dense_dialog = dialog
    elif not dialog.running:
        dialog.solution = getattr(main_window, "solution", None)
    dialog.show()
    dialog.raise_()
    dialog.activateWindow()
    return dialog
