"""The normal-case export dialog: choices, verification, preview (anaglyph / side by side), progress and Cancel.

:func:`open_export_dialog` is what the main window calls (File ▸ Export normal case…). The dialog is a child of
the main window and takes its palette and style, its project and current solution. It computes nothing itself:
every choice change asks :func:`apdesk.export.pipeline.plan_export` for the verified normal-case pair (the
window's solution reused; milliseconds), reduced previews are warped in the thread pool with the pair's own
homographies into a :class:`~apdesk.qt.stereo_view.StereoView`, and Export first runs the pipeline's guard
(:func:`~apdesk.export.pipeline.check_output_dir`: the same refusal, word for word, as ``apdesk export``) and
then :func:`~apdesk.export.pipeline.write_export` in a worker thread with a cancel flag that the resampler checks
between strips. A pair that fails its verification (vertical parallax — naming the suspicious points —, folding)
or a project that is not solved is shown as a message and cannot be exported.
:meth:`ExportDialog.open_stereo_view` shows the pair larger in a window of its own.

The default output folder (:func:`default_output_dir`) is the one last used for the project, else a folder next
to the project when that is a writable user location (never inside apdesk's bundled demo data), else one under
the user's Documents; the folder used is remembered in the settings.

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

import hashlib
import os
import threading
from pathlib import Path
from typing import Any

import numpy as np
from PySide6.QtCore import QObject, QRunnable, QSettings, QStandardPaths, Qt, QThread, QThreadPool, Signal, Slot
from PySide6.QtGui import QPalette
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QFileDialog, QFormLayout, QGroupBox, QHBoxLayout,
                               QLabel, QLineEdit, QMessageBox, QProgressBar, QPushButton, QVBoxLayout, QWidget)

from apdesk.demo.resources import installed_resources
from apdesk.export.normal_case_pair import NormalCasePair
from apdesk.export.pipeline import (ExportInputs, ExportOptions, ExportRefused, check_output_dir, chosen_method,
                                    is_protected, plan_export, refusal_sentence, refusal_title, solve_inputs,
                                    write_export)
from apdesk.export.resample import ExportCancelled, preview_image
from apdesk.export.writer import ExportError
from apdesk.qt.worker_thread import progress_fraction, progress_sentence, start_worker, stop_worker
from apdesk.qt.stereo_view import StereoView, StereoWindow, format_px
from apdesk.qt.window_layout import resize_within_screen

#: Previews are skipped for inputs above this many pixels (they would need the whole scan in memory).
PREVIEW_MAX_PIXELS = 80_000_000
#: Longest side of the dialog's preview and of the stereo window's images [px].
PREVIEW_SIDE = 900
STEREO_WINDOW_SIDE = 1800
#: Settings keys: the folder last used per project (suffixed by a hash of its path) and for any project.
SETTINGS_LAST_DIR = "export/last_dir"
SETTINGS_PROJECT_DIR = "export/project_dir_"


# ---- the default output folder ------------------------------------------------------------------------------
def is_user_location(directory: Path) -> bool:
    """True if ``directory`` lies outside apdesk's own files (the export's guard) and this user can write it."""
    directory = Path(directory).expanduser().resolve()
    if is_protected(directory, installed_resources()):
        return False
    probe = directory
    while not probe.exists():  # the nearest existing folder must let us create the rest
        if probe.parent == probe:
            return False
        probe = probe.parent
    return probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)


def documents_dir() -> Path:
    """The user's Documents folder (QStandardPaths), else the home folder."""
    found = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.DocumentsLocation)
    return Path(found) if found else Path.home()


def project_stem(project: Any) -> str:
    path = getattr(project, "path", None)
    return Path(path).name.split(".")[0] if path else "untitled"


def _project_key(project: Any) -> str | None:
    path = getattr(project, "path", None)
    if not path:
        return None
    return SETTINGS_PROJECT_DIR + hashlib.sha1(str(Path(path).resolve()).encode()).hexdigest()[:16]


def default_output_dir(project: Any, settings: QSettings | None = None) -> Path:
    """Where a project's normal-case pair goes unless the user chooses otherwise.

    1. the folder last used for this project (settings), if it is still a user location;
    2. ``<project folder>/<name>_normal_case`` if the project folder is a writable user location (not inside
       apdesk's resources, e.g. the bundled demo);
    3. ``<folder last used for any project>/<name>_normal_case``;
    4. ``<Documents>/apdesk/<name>_normal_case``.
    """
    name = f"{project_stem(project)}_normal_case"
    key = _project_key(project)
    if settings is not None and key:
        remembered = settings.value(key)
        if remembered and is_user_location(Path(str(remembered))):
            return Path(str(remembered))
    path = getattr(project, "path", None)
    if path and is_user_location(Path(path).parent):
        return Path(path).resolve().parent / name
    if settings is not None:
        last = settings.value(SETTINGS_LAST_DIR)
        if last and is_user_location(Path(str(last)).parent):
            return Path(str(last)).parent / name
    return documents_dir() / "apdesk" / name


def remember_output_dir(project: Any, settings: QSettings | None, directory: Path) -> None:
    """Store ``directory`` as the last output folder (for this project and in general)."""
    if settings is None:
        return
    settings.setValue(SETTINGS_LAST_DIR, str(directory))
    key = _project_key(project)
    if key:
        settings.setValue(key, str(directory))


# ---- workers ------------------------------------------------------------------------------------------------

def linear_scale_figures(H: np.ndarray, size: tuple[int, int], n: int = 9) -> tuple[float, float, float] | None:
    """Linear scale of the warp ``H`` at the image centre and its range over the image.

    The scale is ``√|det J|`` of the projective map (output pixels per input pixel,
    geometric mean over directions): ``det J = det H / w³`` with ``w`` the third
    component of ``H (x, y, 1)ᵀ``.

    Parameters
    ----------
    H : ndarray (3, 3)
        Input pixel ``(x, y, 1)`` → output pixel (1-last).
    size : (int, int)
        ``(width, height)`` of the input image, pixels.
    n : int
        Samples per side of the grid (border included).

    Returns
    -------
    (centre, smallest, largest) or None
        ``None`` when the size is empty or the image reaches the warp's line at infinity.
    """
    w, h = (int(v) for v in size)
    H = np.asarray(H, dtype=float)
    if w < 1 or h < 1 or H.shape != (3, 3) or not np.all(np.isfinite(H)):
        return None
    xs, ys = np.meshgrid(np.linspace(-0.5, w - 0.5, n), np.linspace(-0.5, h - 0.5, n))
    pts = np.column_stack([np.r_[(w - 1) / 2.0, xs.ravel()], np.r_[(h - 1) / 2.0, ys.ravel()],
                           np.ones(n * n + 1)])
    weight = pts @ H[2]
    det = abs(float(np.linalg.det(H)))
    if not det > 0 or not (np.all(weight > 0) or np.all(weight < 0)):
        return None
    scale = np.sqrt(det / np.abs(weight) ** 3)
    return float(scale[0]), float(scale[1:].min()), float(scale[1:].max())

class _ExportWorker(QObject):
    progress = Signal(float, str)
    finished = Signal(list)
    failed = Signal(str)

    def __init__(self, pair: NormalCasePair, inputs: ExportInputs, options: ExportOptions, out_dir: Path,
                 sizes: tuple[tuple[int, int], tuple[int, int]], cancel: threading.Event):
        super().__init__()
        self.pair, self.inputs, self.options, self.out_dir, self.sizes = pair, inputs, options, out_dir, sizes
        self.cancel = cancel

    def _created_dirs(self) -> list[Path]:
        """The folders of ``out_dir`` that do not exist yet (innermost first): removed again if nothing lands."""
        missing, probe = [], self.out_dir
        while not probe.exists() and probe.parent != probe:
            missing.append(probe)
            probe = probe.parent
        return missing

    @Slot()
    def run(self) -> None:
        from apdesk.io.errors import FormatError
        from apdesk.io.images import load_image

        created = self._created_dirs()
        try:
            written = write_export(
                self.pair, self.inputs, self.options, self.out_dir, self.sizes, load_image,
                progress=lambda f, m: _emit_if_alive(self.progress, float(f), str(m)), cancelled=self.cancel.is_set)
        except ExportRefused as exc:
            self._remove_empty(created)
            _emit_if_alive(self.failed, refusal_sentence(exc.message))
        except ExportCancelled:
            self._remove_empty(created)
            _emit_if_alive(self.failed, "Export cancelled; nothing was written.")
        except (ExportError, FormatError) as exc:
            self._remove_empty(created)
            _emit_if_alive(self.failed, f"Export failed: {exc.message}")
        except (OSError, MemoryError, ValueError) as exc:
            self._remove_empty(created)
            _emit_if_alive(self.failed, f"Export failed: {exc}")
        else:
            _emit_if_alive(self.finished, [str(p) for p in written])

    @staticmethod
    def _remove_empty(created: list[Path]) -> None:
        for folder in created:
            try:
                folder.rmdir()  # only if empty
            except OSError:
                return


def _emit_if_alive(signal: Any, *args: Any) -> None:
    """Emit from a worker; when the dialog (or the application) is already gone, drop the result quietly."""
    try:
        signal.emit(*args)
    except RuntimeError:  # "Signal source has been deleted": nobody is left to show it
        pass


class _PreviewSignals(QObject):
    done = Signal(int, object, object)  # generation, pair, (images, previews) | message


class _PreviewTask(QRunnable):
    """Load both images (unless cached) and warp reduced previews with the pair's own homographies."""

    def __init__(self, generation: int, pair: NormalCasePair, paths: dict[str, Path], cached: dict[str, Any],
                 max_side: int = PREVIEW_SIDE):
        super().__init__()
        self.generation, self.pair, self.paths, self.cached = generation, pair, paths, cached
        self.max_side = max_side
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
                previews[side], _ = preview_image(image, H, self.pair.output_size, self.max_side)
            _emit_if_alive(self.signals.done, self.generation, self.pair, (images, previews))
        except FormatError as exc:
            _emit_if_alive(self.signals.done, self.generation, self.pair, exc.message)
        except (ValueError, MemoryError, OSError) as exc:
            _emit_if_alive(self.signals.done, self.generation, self.pair, f"no preview: {exc}")


# ---- the dialog ---------------------------------------------------------------------------------------------
def _is_dark(palette: QPalette) -> bool:
    return palette.color(QPalette.ColorRole.Window).lightness() < 128


class ExportDialog(QDialog):
    """Choices, verification figures, preview and the export with progress and Cancel."""

    export_finished = Signal(list)
    export_failed = Signal(str)
    preview_ready = Signal()

    def __init__(self, project: Any, solution: Any = None, parent: QWidget | None = None,
                 settings: QSettings | None = None):
        super().__init__(parent)
        if parent is not None:  # one application: the main window's palette and style, also if set on it alone
            self.setAttribute(Qt.WidgetAttribute.WA_WindowPropagation)
            self.setPalette(parent.palette())
            if parent.style() is not self.style():
                self.setStyle(parent.style())
        self.setWindowTitle("Export normal-case pair")
        self.project = project
        self.solution = solution
        self.settings = settings
        self.pair: NormalCasePair | None = None
        self.last_written: list[Path] = []
        self.stereo_window: StereoWindow | None = None
        self._images: dict[str, Any] = {}
        self._thread: QThread | None = None
        self._worker: _ExportWorker | None = None
        self._cancel = threading.Event()
        self._preview_generation = 0
        self._sizes: tuple[tuple[int, int], ...] = ((0, 0),)
        self._tasks: set[_PreviewTask] = set()

        # ---- choices
        self.out_edit = QLineEdit(str(default_output_dir(project, settings)))
        self.out_edit.setCursorPosition(0)
        self.out_edit.setToolTip("The folder the normal-case images, the anaglyph and normal_case.json go to")
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        out_row = QHBoxLayout()
        out_row.addWidget(self.out_edit, 1)
        out_row.addWidget(browse)
        self.method_box = self._combo([("3.3 direct from Z", "3.3"), ("3.2 via relative orientation", "3.2")])
        try:  # the project's normal-case method (settings), else 3.3
            self.method_box.setCurrentIndex(self.method_box.findData(chosen_method(getattr(project, "settings", {}))))
        except ExportRefused:
            pass  # an unusable setting: the export says so when it runs
        self.format_box = self._combo([("PNG", "png"), ("TIFF", "tif")])
        self.interp_box = self._combo([("linear", "linear"), ("cubic", "cubic"), ("Lanczos", "lanczos")])
        self.frame_box = self._combo([("whole images", "full"), ("common overlap", "overlap")])
        self.correction_check = QCheckBox("Minimise projective distortion")
        self.correction_check.setToolTip("Turn the normal-case plane about the base to keep both images as little "
                                         "distorted as possible (rows stay common)")
        self.correction_check.setChecked(True)
        self.sbs_check = QCheckBox("Also write a side-by-side image")
        self.homographies_check = QCheckBox("Homographies only (normal_case.json)")
        for w in (self.method_box, self.frame_box):
            w.currentIndexChanged.connect(self.recompute)
        self.correction_check.toggled.connect(self.recompute)

        form = QFormLayout()
        form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        form.addRow("Output folder:", out_row)
        form.addRow("Normal case:", self.method_box)
        form.addRow("Canvas:", self.frame_box)
        form.addRow("", self.correction_check)
        form.addRow("Format:", self.format_box)
        form.addRow("Interpolation:", self.interp_box)
        form.addRow("", self.sbs_check)
        form.addRow("", self.homographies_check)
        choices = QGroupBox("Export")
        choices.setLayout(form)

        # ---- verification figures
        self.status = QLabel("")  # the problem, when there is one
        self.status.setWordWrap(True)
        self.status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.figures: dict[str, QLabel] = {}
        figures = QFormLayout()
        for key, label in (("size", "Output size:"), ("points", "Points:"), ("vertical", "Vertical parallax:"),
                           ("horizontal", "Horizontal parallax:"), ("distortion", "Distortion:")):
            value = QLabel("—")
            value.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
            value.setWordWrap(True)  # a long figure wraps instead of being cut at the dialog's edge
            self.figures[key] = value
            figures.addRow(label, value)
        check = QVBoxLayout()
        check.addLayout(figures)
        check.addWidget(self.status)
        self.check_box = QGroupBox("Verification")
        self.check_box.setLayout(check)

        self.stereo_button = QPushButton("Open stereo view…")
        self.stereo_button.setToolTip("The normal-case pair in a larger window of its own")
        self.stereo_button.clicked.connect(self.open_stereo_view)

        side = QVBoxLayout()
        side.addWidget(choices)
        side.addWidget(self.check_box)
        side.addWidget(self.stereo_button, 0, Qt.AlignmentFlag.AlignRight)
        side.addStretch(1)
        side_widget = QWidget()
        side_widget.setLayout(side)
        side_widget.setMinimumWidth(330)  # 470 where there is room; less on a 1024 px screen
        side_widget.setMaximumWidth(470)
        side.setContentsMargins(0, 0, 0, 0)

        self.view = StereoView()
        self.view.setMinimumSize(400, 300)

        # ---- progress and buttons
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setValue(0)
        self.progress.setFormat("%p%")
        self.progress.setVisible(False)
        self.progress_label = QLabel("")
        self.progress_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.export_button = QPushButton("Export")
        self.export_button.setDefault(True)
        self.export_button.clicked.connect(self.start_export)
        self.cancel_button = QPushButton("Close")
        self.cancel_button.clicked.connect(self._cancel_or_close)
        buttons = QHBoxLayout()
        buttons.addWidget(self.progress_label, 1)
        buttons.addWidget(self.progress, 1)
        buttons.addWidget(self.export_button)
        buttons.addWidget(self.cancel_button)

        top = QHBoxLayout()
        top.addWidget(side_widget, 0)
        top.addWidget(self.view, 1)
        layout = QVBoxLayout(self)
        layout.addLayout(top, 1)
        layout.addLayout(buttons)
        resize_within_screen(self, 1280, 660)
        self.recompute()
        self.export_button.setFocus()

    # ---- helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _combo(items: list[tuple[str, str]]) -> QComboBox:
        box = QComboBox()
        for label, value in items:
            box.addItem(label, value)
        return box

    def _browse(self) -> None:
        d = QFileDialog.getExistingDirectory(self, "Output folder", self.out_edit.text())
        if d:
            self.out_edit.setText(d)

    def options(self) -> dict[str, Any]:
        """The output choices as keyword arguments (format, interpolation, products)."""
        return {"fmt": self.format_box.currentData(), "interpolation": self.interp_box.currentData(),
                "with_side_by_side": self.sbs_check.isChecked(),
                "homographies_only": self.homographies_check.isChecked()}

    def export_options(self) -> ExportOptions:
        """All choices of the dialog as the pipeline's :class:`~apdesk.export.pipeline.ExportOptions`."""
        return ExportOptions(method=self.method_box.currentData(), frame=self.frame_box.currentData(),
                             projective_correction=self.correction_check.isChecked(),
                             protected_dirs=installed_resources(),
                             **self.options())

    def export_inputs(self) -> ExportInputs:
        """The project's points, photographs, settings and file (``ExportRefused`` without both photographs)."""
        return ExportInputs.from_project(self.project)

    def _image_paths(self) -> tuple[Path | None, Path | None]:
        images = getattr(self.project, "images", {}) or {}
        return images.get("left"), images.get("right")

    def _set_status(self, text: str, error: bool = False) -> None:
        colour = ("#ff8787" if _is_dark(self.palette()) else "#b71c1c") if error else None
        self.status.setStyleSheet(f"color: {colour}; font-weight: 600;" if colour else "")
        self.status.setText(text)
        self.status.setVisible(bool(text))

    def _show_figures(self, pair: NormalCasePair | None) -> None:
        if pair is None or not pair:
            for label in self.figures.values():
                label.setText("—")
            return
        vp, hp, d = pair.vertical_parallax_px, pair.horizontal_parallax_px, pair.distortion
        self.figures["size"].setText(f"{pair.output_size[0]} × {pair.output_size[1]} px (method {pair.method})")
        checks = sum(1 for p in self.project.points if getattr(p, "check", False) and p.is_paired)
        self.figures["points"].setText(f"{len(pair.points)} measured in both images"
                                       + (f" ({checks} check points)" if checks else ""))
        self.figures["vertical"].setText(f"{vp['rms']:.2f} px rms, {vp['max']:.2f} px max")
        self.figures["horizontal"].setText(f"{format_px(hp['min'])} … {format_px(hp['max'])} px (median 0)")
        scales = [linear_scale_figures(H, size) for H, size in zip((pair.H_left, pair.H_right), self._sizes)]
        if len(scales) == 2 and all(sc is not None for sc in scales):
            (c_l, lo_l, hi_l), (c_r, lo_r, hi_r) = scales
            scale_text = (f"scale at centre {c_l:.2f} / {c_r:.2f}, {lo_l:.2f}–{hi_l:.2f} / "
                          f"{lo_r:.2f}–{hi_r:.2f} across the image")
        else:
            scale_text = (f"scale varies ×{d['left']['weight_ratio']:.2f} / ×{d['right']['weight_ratio']:.2f} "
                          "across the image")
        self.figures["distortion"].setText(
            f"{d['left']['orthogonality_deg']:.1f}° / {d['right']['orthogonality_deg']:.1f}°, {scale_text} "
            "(left / right)")
        self.figures["distortion"].setToolTip(
            "Angle between the warped image midlines (90° = no shear). Scale: output pixels per input pixel "
            "(√|det J| of the warp) at the image centre and its range over the image (constant = affine). "
            f"The projective weight varies ×{d['left']['weight_ratio']:.2f} / ×{d['right']['weight_ratio']:.2f} "
            "(1.00 = affine).")

    def _refuse(self, message: str, view_message: str = "") -> None:
        self._preview_generation += 1  # a preview on its way is stale
        self._set_status(message, error=True)
        self._show_figures(None)
        self.view.clear(view_message)
        self.export_button.setEnabled(False)
        self.stereo_button.setEnabled(False)

    # ---- the pair ----------------------------------------------------------------------------------
    def set_solution(self, solution: Any) -> None:
        """A new solution of the window's project (after a re-solve): recompute the pair and the preview."""
        window = self.parent()
        if self.running or (window is not None and getattr(window, "project", self.project) is not self.project):
            return
        self.solution = solution
        self.recompute()

    @Slot()
    def recompute(self) -> None:
        """Recompute the verified pair for the current choices and refresh figures and preview."""
        from apdesk.io.errors import FormatError
        from apdesk.io.images import image_size

        self.pair = None
        self.export_button.setEnabled(False)
        try:
            inputs = self.export_inputs()
        except ExportRefused:
            self._refuse("Load both photographs (File ▸ Open image) before exporting a normal-case pair.")
            return
        left, right = inputs.left_image, inputs.right_image
        try:
            sizes = self._sizes = image_size(left), image_size(right)
        except (FormatError, OSError) as exc:
            self._refuse(f"Cannot read the photographs: {getattr(exc, 'message', None) or exc}")
            return
        try:
            if not self.solution:  # solved once here when the window handed none
                self.solution = solve_inputs(inputs)
            pair = plan_export(inputs, self.export_options(), sizes, self.solution)
        except ExportRefused as exc:
            if exc.stage == "solve":
                self._refuse(f"The stereo pair is not solved yet, so there is nothing to export.\n{exc.message}.",
                             "not solved")
            else:
                self._refuse(refusal_sentence(exc.message), refusal_title(exc.code))
            return
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # defensive: never a traceback here
            self._refuse(f"The normal case could not be computed: {exc}")
            return
        self.pair = pair
        self._set_status("")
        self._show_figures(pair)
        self.export_button.setEnabled(not self.running)
        self.stereo_button.setEnabled(True)
        self._update_preview(left, right, sizes)

    def _cached(self, left: Path, right: Path) -> dict[str, Any]:
        return {side: self._images.get(side) if self._images.get(f"{side}_path") == path else None
                for side, path in (("left", left), ("right", right))}

    def _start_preview(self, generation: int, pair: NormalCasePair, max_side: int, slot: Any) -> None:
        left, right = self._image_paths()
        task = _PreviewTask(generation, pair, {"left": left, "right": right}, self._cached(left, right), max_side)
        task.setAutoDelete(False)
        self._tasks.add(task)  # keep the signals object alive until it reported
        task.signals.done.connect(slot)
        task.signals.done.connect(lambda *_: self._tasks.discard(task))
        QThreadPool.globalInstance().start(task)

    def _update_preview(self, left: Path, right: Path, sizes: tuple[tuple[int, int], tuple[int, int]]) -> None:
        """Compute the reduced previews in the thread pool (loading a scan can take seconds)."""
        self._preview_generation += 1
        if max(w * h for w, h in sizes) > PREVIEW_MAX_PIXELS:
            self.view.clear("preview skipped for very large images")
            return
        self.view.info.setText("computing the preview…")
        self._start_preview(self._preview_generation, self.pair, PREVIEW_SIDE, self._on_preview)

    def _keep_images(self, images: dict[str, Any]) -> None:
        for side in ("left", "right"):
            self._images[side], self._images[f"{side}_path"] = images[side]

    def _show_result(self, view: StereoView, pair: NormalCasePair, result: object) -> bool:
        """Show a preview task's result (or its message) in ``view``; True if images are shown."""
        if isinstance(result, str):
            view.clear(result)
            return False
        images, previews = result
        self._keep_images(images)
        view.set_pair(previews["left"], previews["right"], pair.output_size, pair.points)
        return True

    @Slot(int, object, object)
    def _on_preview(self, generation: int, pair: NormalCasePair, result: object) -> None:
        if generation != self._preview_generation or pair is not self.pair:
            return  # a newer choice is on its way
        if not self._show_result(self.view, pair, result):
            return
        if self.stereo_window is not None and self.stereo_window.isVisible():
            self._fill_stereo_window()
        self.preview_ready.emit()

    # ---- the stereo window -------------------------------------------------------------------------
    def open_stereo_view(self) -> StereoWindow | None:
        """Show the current pair (same homographies and choices as the export) larger in its own window."""
        if self.pair is None or not self.pair:
            return None
        if self.stereo_window is None:
            self.stereo_window = StereoWindow(self, mode=self.view.mode)
        self._fill_stereo_window()
        self.stereo_window.show()
        self.stereo_window.raise_()
        return self.stereo_window

    def _fill_stereo_window(self) -> None:
        window = self.stereo_window
        if window is None or self.pair is None or not self.pair:
            return
        left, right = self._image_paths()
        if max(w * h for w, h in self._sizes) > PREVIEW_MAX_PIXELS:
            window.view.clear("preview skipped for very large images")
            return
        window.view.info.setText("computing…")
        plane = "projective distortion minimised" if self.correction_check.isChecked() else "the paper's plane"
        window.source.setText(f"{Path(left).name} / {Path(right).name} in the normal case (method "
                              f"{self.pair.method}, {plane}, {self.frame_box.currentText()}); shown reduced to at "
                              f"most {STEREO_WINDOW_SIDE} px, the homographies of the export")
        self._start_preview(self._preview_generation, self.pair, STEREO_WINDOW_SIDE, self._on_stereo_images)

    @Slot(int, object, object)
    def _on_stereo_images(self, generation: int, pair: NormalCasePair, result: object) -> None:
        if self.stereo_window is not None and pair is self.pair:
            self._show_result(self.stereo_window.view, pair, result)

    # ---- export ------------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._thread is not None

    @Slot()
    def start_export(self) -> None:
        if self.pair is None or not self.pair or self.running:
            return
        if not self.out_edit.text().strip():
            self._set_status("Choose an output folder.", error=True)
            return
        out_dir = Path(self.out_edit.text().strip()).expanduser()
        inputs, options = self.export_inputs(), self.export_options()
        try:  # the pipeline's guard, before any work (the worker checks again)
            check_output_dir(out_dir, inputs, options)
        except ExportRefused as exc:
            self._set_status(refusal_sentence(exc.message), error=True)
            self.export_failed.emit(exc.message)
            return
        self._cancel.clear()
        self._worker = _ExportWorker(self.pair, inputs, options, out_dir, self._sizes, self._cancel)
        self.export_button.setEnabled(False)
        self.cancel_button.setText("Cancel")
        self.progress.setValue(0)
        self.progress.setVisible(True)
        self.progress_label.setText("starting…")
        self._thread = start_worker(self, self._worker, self._on_progress, self._on_finished, self._on_failed)

    def cancel_export(self) -> None:
        self._cancel.set()
        self.progress_label.setText("cancelling…")

    @Slot(float, str)
    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.setValue(progress_fraction(fraction))
        if not self._cancel.is_set():
            self.progress_label.setText(progress_sentence(message))

    def _stop_thread(self) -> None:
        stop_worker(self._thread)
        self._thread, self._worker = None, None
        self.export_button.setEnabled(bool(self.pair))
        self.cancel_button.setText("Close")

    @Slot(list)
    def _on_finished(self, written: list) -> None:
        self._stop_thread()
        self.progress.setValue(1000)
        self.last_written = [Path(p) for p in written]
        folder = self.last_written[0].parent if written else Path(self.out_edit.text())
        remember_output_dir(self.project, self.settings, folder)
        self.progress_label.setText(f"Wrote {len(written)} files to {folder}")
        self.progress_label.setToolTip("\n".join(str(p) for p in written))
        self.export_finished.emit(written)

    @Slot(str)
    def _on_failed(self, message: str) -> None:
        self._stop_thread()
        self.progress.setValue(0)
        self.progress.setVisible(False)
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
        if self.stereo_window is not None:
            self.stereo_window.close()
        super().closeEvent(event)


def open_export_dialog(main_window: Any, solution: Any = None) -> ExportDialog | None:
    """Open (or raise) the export dialog for ``main_window.project`` with ``solution`` (``main_window.solution``).

    The dialog is a child of the window (its palette and style), uses its settings to remember the output folder,
    and follows its re-solves (``main_window.solved``) while it is open. The solution is reused as it is (the
    export solves nothing again); without one the dialog solves the project once.
    """
    project = getattr(main_window, "project", None)
    if project is None:
        QMessageBox.information(main_window, "Export normal case", "Open a project first.")
        return None
    if solution is None:
        solution = getattr(main_window, "solution", None)
    dialog = getattr(main_window, "_export_dialog", None)
    if dialog is not None and dialog.project is project:
        dialog.set_solution(solution)
        dialog.show()
        dialog.raise_()
        dialog.activateWindow()
        return dialog
    if dialog is not None:
        dialog.close()
        dialog.deleteLater()
    dialog = ExportDialog(project, solution, main_window, settings=getattr(main_window, "settings", None))
    solved = getattr(main_window, "solved", None)
    if solved is not None and hasattr(solved, "connect"):
        solved.connect(dialog.set_solution)
    main_window._export_dialog = dialog
    dialog.show()
    return dialog
