"""Single-photograph mode: control points on one image, 8 parameters, approximation, resection.

Opened from the workspace's *Tools ▸ Single photograph…* (``open_single_photo(main_window)``).
The window works on one of the two photographs (left or right; switching takes the other
photograph's control points from the project) and keeps its own list of control points: click
on the image to measure a point, type X, Y, Z in the table (or import them, see
:mod:`apdesk.io.control_csv`), drag a marker to move it. Every change re-orients the
photograph at once:

* the 8-parameter transformation (film -> control plane) from the points with the first
  point's Z, and from it the approximate exterior orientation;
* the collinearity resection from that approximation with all points, its rms and the
  standard deviations, and each point's residual, drawn on the image as an exaggerated
  vector (the factor and a scale note are shown under the image);
* the plane's vanishing line (the horizon of the control plane) where it falls in view,
  and the Scheimpflug line S of the control plane (plane ∩ lens plane, paper 1.6) in object
  coordinates — its image lies at infinity, so it is reported, not drawn.

Camera, side and points are kept in the project's ``"single_photo"`` section (saved with the
project file, see :mod:`apdesk.io.project_file`). Every edit is one
:class:`~apdesk.commands.single_photo.SinglePhotoEditCommand` on the workspace's undo stack, so the workspace knows the
project is modified and Undo/Redo (Ctrl+Z, Ctrl+Shift+Z in either window) take edits back;
opening the tool is no edit. A drag is one step, consecutive camera edits merge.

Conventions (also in the results text): pixels x right, y down; film x right, y up, origin at
the principal point, mm: ``x_film = (x - px) s``, ``y_film = -(y - py) s``; object right-handed,
Z up; ``M = R3(kappa) R2(phi) R1(omega)`` object -> image; ``x = -f m1.(X-XL)/m3.(X-XL)``.

Signals (of :class:`SinglePhotoWindow`)
---------------------------------------
oriented(object)
    Emitted after every re-orientation with the :class:`PhotographOrientation` (may test False).
"""

from __future__ import annotations

import math
import textwrap
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor, QFont, QKeySequence, QUndoStack
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFileDialog, QFormLayout, QHBoxLayout, QHeaderView, QLabel,
                               QMainWindow, QMessageBox, QPlainTextEdit, QPushButton, QSplitter, QTableWidget,
                               QTableWidgetItem, QVBoxLayout, QWidget)

from apdesk.commands.single_photo import SINGLE_PHOTO_SECTION, SinglePhotoEditCommand
from apdesk.core.conventions import film_from_pixels, pixel_line_from_film_line, pixel_offsets_from_film
from apdesk.core.projectivity import line_segment_in_rectangle
from apdesk.core.resection import PhotographOrientation, orient_photograph, scheimpflug_line_on_plane
from apdesk.io.control_csv import OBJECT_COLUMNS, RESECTION_COLUMNS, read_control_csv, write_control_csv
from apdesk.io.errors import FormatError
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.overlays import Marker

COLUMNS = ("id", "x px", "y px", "X", "Y", "Z", "dx µm", "dy µm")
RESIDUAL_COLOR = QColor("#ff3b3b")
HORIZON_COLOR = QColor("#ffd54a")
WARNING_COLOR = QColor("#c45500")  # the status line when the photograph is not oriented
#: The longest residual vector is drawn about this fraction of the image diagonal.
VECTOR_FRACTION = 0.06
#: Residuals below this (px) are rounding noise of exact data: no vectors are drawn.
NEGLIGIBLE_RESIDUAL_PX = 1e-4


@dataclass
class ControlPoint:
    """One control point of the single-photo tool (pixels; object coordinates or None)."""

    id: str
    xy: tuple[float, float]
    xyz: tuple[float, float, float] | None = None
    typed: tuple[str, str, str] = ("", "", "")  # X, Y, Z as typed while incomplete


def nice_factor(value: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``value`` (>= 1)."""
    if not math.isfinite(value) or value <= 1.0:
        return 1.0
    k = math.floor(math.log10(value))
    for m in (5.0, 2.0, 1.0):
        if m * 10**k <= value:
            return m * 10**k
    return 10.0**k


class SinglePhotoWindow(QMainWindow):
    """The single-photograph tool (see the module docstring)."""

    oriented = Signal(object)

    def __init__(self, main_window=None, side: str = "left") -> None:
        super().__init__(main_window)
        self.setWindowTitle("apdesk — single photograph")
        self.main_window = main_window
        self.side = side
        self.points: list[ControlPoint] = []
        self.selected_id: str | None = None
        self.solution: PhotographOrientation | None = None
        self._filling = False
        self._next = 1
        self.vector_factor = 1.0
        self.horizon_visible = False
        self._restoring = False
        self._project_seen = self._project()

        self.pane = ImagePane(side)
        self.residual_item = pg.PlotCurveItem(pen=pg.mkPen(RESIDUAL_COLOR, width=2), connect="pairs")
        self.horizon_item = pg.PlotCurveItem(pen=pg.mkPen(HORIZON_COLOR, width=2, style=Qt.PenStyle.DashLine))
        for item, z in ((self.residual_item, 20), (self.horizon_item, 15)):
            item.setZValue(z)
            self.pane.viewbox.addItem(item, ignoreBounds=True)
        self.scale_note = QLabel("")
        self.scale_note.setStyleSheet("color: #ff8a80; padding: 2px 6px; background: #2b2d31;")

        left = QWidget()
        lv = QVBoxLayout(left)
        lv.setContentsMargins(0, 0, 0, 0)
        lv.setSpacing(0)
        lv.addWidget(self.pane, 1)
        lv.addWidget(self.scale_note)

        self.side_box = QComboBox()
        self.side_box.addItems(["left", "right"])
        self.side_box.setCurrentText(side)
        self.focal = self._spin(152.0, 0.001, 10000.0, 4, " mm")
        self.pixel_size = self._spin(0.012, 1e-6, 10.0, 6, " mm")
        self.pp_x = self._spin(0.0, -1e7, 1e7, 2, " px")
        self.pp_y = self._spin(0.0, -1e7, 1e7, 2, " px")
        form = QFormLayout()
        form.addRow("Photograph", self.side_box)
        form.addRow("Focal length f", self.focal)
        form.addRow("Pixel size", self.pixel_size)
        form.addRow("Principal point x", self.pp_x)
        form.addRow("Principal point y", self.pp_y)

        self.btn_project = QPushButton("From project")
        self.btn_project.setToolTip("Take the points of this photograph that have object coordinates")
        self.btn_import = QPushButton("Import CSV…")
        self.btn_import.setToolTip("id,x,y,X,Y,Z (new points) or id,X,Y,Z (object coordinates by id)")
        self.btn_save = QPushButton("Save CSV…")
        self.btn_remove = QPushButton("Remove point")
        self.btn_rectify = QPushButton("Rectify plane…")
        self.btn_rectify.setToolTip("Rectify the photograph onto the control plane (image + world file), paper 1.6")
        buttons = QHBoxLayout()
        for b in (self.btn_project, self.btn_import, self.btn_save, self.btn_remove, self.btn_rectify):
            buttons.addWidget(b)

        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.verticalHeader().setVisible(False)
        self.table.setSelectionBehavior(QTableWidget.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QTableWidget.SelectionMode.SingleSelection)
        header = self.table.horizontalHeader()
        for col in range(len(COLUMNS)):  # the typed object coordinates take the spare width
            header.setSectionResizeMode(col, QHeaderView.ResizeMode.Stretch if COLUMNS[col] in "XYZ"
                                        else QHeaderView.ResizeMode.ResizeToContents)

        self.results = QPlainTextEdit()
        self.results.setReadOnly(True)
        self.results.setLineWrapMode(QPlainTextEdit.LineWrapMode.NoWrap)
        mono = QFont("monospace")
        mono.setStyleHint(QFont.StyleHint.Monospace)
        self.results.setFont(mono)
        self.status = QLabel("")
        self.status.setWordWrap(True)

        right = QWidget()
        rv = QVBoxLayout(right)
        rv.addLayout(form)
        rv.addLayout(buttons)
        rv.addWidget(self.table, 2)
        rv.addWidget(self.status)
        rv.addWidget(self.results, 3)

        splitter = QSplitter(Qt.Orientation.Horizontal)
        splitter.addWidget(left)
        splitter.addWidget(right)
        splitter.setSizes([900, 560])
        self.setCentralWidget(splitter)
        self.resize(1480, 900)

        self.pane.clicked.connect(self._on_clicked)
        self.pane.point_clicked.connect(lambda _s, pid: self.select(pid))
        self.pane.point_dragged.connect(self._on_dragged)
        self.side_box.currentTextChanged.connect(self.choose_side)
        for spin in (self.focal, self.pixel_size, self.pp_x, self.pp_y):
            spin.valueChanged.connect(lambda _v: self.recompute())
        self.table.cellChanged.connect(self._on_cell_changed)
        self.table.itemSelectionChanged.connect(self._on_table_selection)
        self.btn_project.clicked.connect(self.load_from_project)
        self.btn_import.clicked.connect(self.import_dialog)
        self.btn_save.clicked.connect(self.save_dialog)
        self.btn_remove.clicked.connect(self.remove_selected)
        self.btn_rectify.clicked.connect(self.rectify_dialog)
        # follow the workspace: another document (set_project re-solves) or a newly loaded photograph
        solved = getattr(main_window, "solved", None)
        if solved is not None:
            solved.connect(self._on_workspace_solved)
        images_ready = getattr(main_window, "images_ready", None)
        if images_ready is not None:
            images_ready.connect(self._show_workspace_image)
        stack = self._undo_stack()
        if stack is not None:  # the workspace's history: Ctrl+Z works in this window too
            for make, text, key in ((stack.createUndoAction, "&Undo", QKeySequence.StandardKey.Undo),
                                    (stack.createRedoAction, "&Redo", QKeySequence.StandardKey.Redo)):
                action = make(self, text)
                action.setShortcut(key)
                self.addAction(action)
        with self._quietly():  # the empty start must not overwrite a saved state
            self.set_side(side)

    @contextmanager
    def _quietly(self) -> Iterator[None]:
        """Show a state without writing it to the project (restores, undo/redo, adoption)."""
        old, self._restoring = self._restoring, True
        try:
            yield
        finally:
            self._restoring = old

    @staticmethod
    def _spin(value: float, lo: float, hi: float, decimals: int, suffix: str) -> QDoubleSpinBox:
        box = QDoubleSpinBox()
        box.setRange(lo, hi)
        box.setDecimals(decimals)
        box.setValue(value)
        box.setSuffix(suffix)
        box.setKeyboardTracking(False)
        return box

    # ---------------------------------------------------------------- image and camera
    def set_side(self, side: str) -> None:
        """Work on the left or right photograph of the workspace (its image is shared)."""
        self.side = side
        pyramid, path = self._workspace_image(side)
        self.pane.side = side
        self.pane.set_pyramid(pyramid, path)
        if pyramid is not None:
            self._centre_principal_point(pyramid.width, pyramid.height)
        self.recompute()

    def choose_side(self, side: str) -> None:
        """Switch photograph (one undo step): its control points from the project replace the
        others, whose pixel coordinates belong to the other image."""
        if side == self.side:
            return
        with self._quietly():
            self.points = []
            self.selected_id = None
            self.set_side(side)
            self.load_from_project()
        self.recompute()
        with _Blocked(self.side_box):
            self.side_box.setCurrentText(side)
        found = len(self.points)
        note = self.status.text() if not self.solution else ""
        self.status.setText(f"{side.capitalize()} photograph: {found} control points from the project"
                            + (f". {note}" if note else ""))

    def _workspace_image(self, side: str):
        mw = self.main_window
        if mw is not None and hasattr(mw, "panes") and side in mw.panes:
            return mw.panes[side].pyramid, mw.panes[side].path
        return None, None

    def _show_workspace_image(self) -> None:
        """The workspace (re)loaded its photographs: show this side's (the camera is kept)."""
        if self.main_window is None:
            return
        pyramid, path = self._workspace_image(self.side)
        if pyramid is not self.pane.pyramid:
            self.pane.set_pyramid(pyramid, path)
            self.recompute()

    def _on_workspace_solved(self, _solution) -> None:
        if self._project() is not self._project_seen:
            self._adopt_project()

    def set_image(self, image: np.ndarray, path: Path | None = None) -> None:
        """Show an image array (for use without a workspace, and in tests)."""
        self.pane.set_image_array(image, path)
        self._centre_principal_point(image.shape[1], image.shape[0])
        self.recompute()

    def _centre_principal_point(self, width: int, height: int) -> None:
        with _Blocked(self.pp_x, self.pp_y):
            self.pp_x.setValue((width - 1) / 2.0)
            self.pp_y.setValue((height - 1) / 2.0)

    def set_camera(self, focal: float, pixel_size: float, principal_point: tuple[float, float]) -> None:
        with _Blocked(self.focal, self.pixel_size, self.pp_x, self.pp_y):
            self.focal.setValue(focal)
            self.pixel_size.setValue(pixel_size)
            self.pp_x.setValue(principal_point[0])
            self.pp_y.setValue(principal_point[1])
        self.recompute()

    @property
    def principal_point(self) -> tuple[float, float]:
        return (self.pp_x.value(), self.pp_y.value())

    # ---------------------------------------------------------------- points
    def _fresh_id(self) -> str:
        ids = {p.id for p in self.points}
        while f"C{self._next}" in ids:
            self._next += 1
        return f"C{self._next}"

    def point(self, point_id: str) -> ControlPoint | None:
        return next((p for p in self.points if p.id == point_id), None)

    def add_point(self, xy: tuple[float, float], xyz=None, point_id: str | None = None) -> ControlPoint:
        pid = point_id or self._fresh_id()
        p = self.point(pid)
        if p is None:
            p = ControlPoint(pid, (0.0, 0.0))
            self.points.append(p)
        p.xy = (float(xy[0]), float(xy[1]))
        if xyz is not None:
            p.xyz = tuple(float(v) for v in xyz)
        self.selected_id = pid
        self.recompute()
        return p

    def set_points(self, points: list[ControlPoint]) -> None:
        self.points = list(points)
        self.selected_id = None
        self.recompute()

    def remove_selected(self) -> None:
        if self.selected_id is None:
            return
        self.points = [p for p in self.points if p.id != self.selected_id]
        self.selected_id = None
        self.recompute()

    def select(self, point_id: str | None) -> None:
        self.selected_id = point_id
        self._fill_table()
        self._update_markers()

    def _on_clicked(self, _side: str, x: float, y: float) -> None:
        if self.pane.image_size is None:
            return
        self.add_point((x, y))
        self.status.setText(f"Point {self.selected_id} measured: type its X, Y, Z in the table")

    def _on_dragged(self, _side: str, point_id: str, x: float, y: float, finished: bool) -> None:
        p = self.point(point_id)
        if p is None:
            return
        p.xy = (x, y)
        if finished:
            self.recompute()
        else:
            self._update_markers()

    def load_from_project(self) -> None:
        """Control points of the workspace project measured in this photograph."""
        mw = self.main_window
        project = getattr(mw, "project", None)
        if project is None:
            return
        found = [ControlPoint(p.id, p.xy(self.side), p.object_xyz) for p in project
                 if p.object_xyz is not None and p.xy(self.side) is not None]
        known = {p.id for p in found}
        self.set_points(found + [p for p in self.points if p.id not in known])
        self.status.setText(f"{len(found)} control points from the project")

    def import_csv(self, path: str) -> str:
        """Import ``id,x,y,X,Y,Z`` (points) or ``id,X,Y,Z`` (object coordinates by id); returns a message."""
        try:
            table = read_control_csv(path, (RESECTION_COLUMNS, OBJECT_COLUMNS))
        except FormatError as exc:
            return exc.message
        if table.columns == RESECTION_COLUMNS:
            for pid, row in zip(table.ids, table.values):
                existing = self.point(pid)
                if existing is None:
                    self.points.append(ControlPoint(pid, (row[0], row[1]), tuple(row[2:5])))
                else:
                    existing.xy, existing.xyz = (row[0], row[1]), tuple(row[2:5])
            message = f"{len(table)} points imported"
        else:
            unknown = [pid for pid in table.ids if self.point(pid) is None]
            for pid, row in zip(table.ids, table.values):
                if self.point(pid) is not None:
                    self.point(pid).xyz = tuple(row)
            message = f"object coordinates of {len(table) - len(unknown)} points imported"
            if unknown:
                message += f"; not measured yet: {', '.join(unknown[:8])}"
        self.recompute()
        return message

    def import_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import control points", "", "CSV (*.csv *.txt);;All files (*)")
        if path:
            self.status.setText(self.import_csv(path))

    def save_csv(self, path: str) -> None:
        """Write ``id,x,y,X,Y,Z`` atomically (points without object coordinates are skipped).

        Raises
        ------
        FormatError
            When the file cannot be written (the old file is then intact).
        """
        done = [p for p in self.points if p.xyz is not None]
        write_control_csv(path, [p.id for p in done], np.array([(*p.xy, *p.xyz) for p in done], float).reshape(-1, 5))

    def save_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save control points", "control.csv", "CSV (*.csv)")
        if path:
            try:
                self.save_csv(path)
            except FormatError as exc:
                QMessageBox.warning(self, "apdesk", exc.message)

    # ---------------------------------------------------------------- persistence
    SECTION = SINGLE_PHOTO_SECTION

    def _project(self):
        return getattr(self.main_window, "project", None)

    def _undo_stack(self) -> QUndoStack | None:
        stack = getattr(self.main_window, "undo_stack", None)
        return stack if isinstance(stack, QUndoStack) else None

    def state(self) -> dict:
        """The JSON-serialisable state kept in the project file's ``"single_photo"`` section."""
        return {
            "side": self.side,
            "focal_mm": self.focal.value(),
            "pixel_size_mm": self.pixel_size.value(),
            "principal_point_px": list(self.principal_point),
            "points": [{"id": p.id, "xy": list(p.xy), "xyz": None if p.xyz is None else list(p.xyz)}
                       for p in self.points],
        }

    def _store_in_project(self) -> None:
        """Write the state into the project: one undo step on the workspace's stack.

        The workspace's undo stack is its record of unsaved changes, so the step both marks
        the project modified and lets Ctrl+Z (in either window) take the edit back.
        """
        project = self._project()
        if project is None or self._restoring:
            return
        if project is not self._project_seen:  # the workspace opened another document
            self._adopt_project()
            return
        old = project.extra_sections.get(self.SECTION)
        new = self.state()
        if old == new:
            return
        stack = self._undo_stack()
        if stack is None:
            project.extra_sections[self.SECTION] = new
        else:
            stack.push(SinglePhotoEditCommand(self, project, old, new))

    def _adopt_project(self) -> None:
        """Show the workspace's current project: its saved section, else its control points."""
        self._project_seen = self._project()
        with self._quietly():
            self._show_workspace_image()
            if not self.restore_from_project():
                self.points = []
                self.selected_id = None
                self.load_from_project()

    def apply_state(self, data: dict | None) -> bool:
        """Show a saved state (no undo step); ``None``: the project's own control points.

        Returns False (and changes nothing) when ``data`` is not a valid state.
        """
        if data is None:
            with self._quietly():
                self.points = []
                self.load_from_project()
            return True
        try:
            points = [ControlPoint(str(d["id"]), (float(d["xy"][0]), float(d["xy"][1])),
                                   None if d.get("xyz") is None else tuple(float(v) for v in d["xyz"]))
                      for d in data.get("points", [])]
            camera = (float(data["focal_mm"]), float(data["pixel_size_mm"]),
                      tuple(float(v) for v in data["principal_point_px"]))
            side = data.get("side", self.side)
        except (AttributeError, KeyError, TypeError, ValueError, IndexError):
            return False
        finite = [camera[0], camera[1], *camera[2]] + [v for p in points for v in (*p.xy, *(p.xyz or ()))]
        if len(camera[2]) != 2 or not all(math.isfinite(v) for v in finite):
            return False
        with self._quietly():
            if side in ("left", "right") and side != self.side:
                with _Blocked(self.side_box):
                    self.side_box.setCurrentText(side)
                self.set_side(side)
            self.set_camera(camera[0], camera[1], (camera[2][0], camera[2][1]))
            self.points = points
            if self.point(self.selected_id or "") is None:
                self.selected_id = None
            self.recompute()
        return True

    def restore_from_project(self) -> bool:
        """Restore camera and points saved in the project; False when there is nothing (valid)."""
        project = self._project()
        self._project_seen = project
        data = getattr(project, "extra_sections", {}).get(self.SECTION) if project is not None else None
        return isinstance(data, dict) and self.apply_state(data)

    # ---------------------------------------------------------------- rectification
    def _image_pixels(self) -> np.ndarray | None:
        """The photograph's pixels: re-read from its file (exact), else the display base level."""
        path = self.pane.path
        if path is not None and Path(path).exists():
            from apdesk.io.images import load_image

            try:
                return load_image(path)
            except FormatError:
                pass
        return None if self.pane.pyramid is None else self.pane.pyramid.base

    def plane_control(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixels and X, Y of the control points on the plane (the first point's Z)."""
        from apdesk.core.resection import plane_mask

        usable = [p for p in self.points if p.xyz is not None]
        xyz = np.array([p.xyz for p in usable], float).reshape(-1, 3)
        on = plane_mask(xyz)
        return np.array([p.xy for p in usable], float).reshape(-1, 2)[on], xyz[on, :2]

    def suggested_gsd(self) -> float:
        """About the photograph's own ground resolution: control extent on the plane / in pixels."""
        px, xy = self.plane_control()
        if len(px) < 2:
            return 1.0
        ratio = np.linalg.norm(np.ptp(xy, axis=0)) / max(1e-9, float(np.linalg.norm(np.ptp(px, axis=0))))
        return float(f"{ratio:.2g}")

    def rectify_to(self, path: str, gsd: float) -> str:
        """Rectify onto the control plane and write ``path`` + world file; returns a message."""
        from apdesk.export.rectify import rectify_plane, write_rectification

        image = self._image_pixels()
        if image is None:
            return "no photograph to rectify"
        px, xy = self.plane_control()
        rect = rectify_plane(image, px, xy, gsd)
        if not rect:
            return f"Not rectified: {rect.error_message}"
        try:
            image_path, world = write_rectification(path, rect)
        except (OSError, ValueError) as exc:
            return f"Not written: {exc}"
        h, w = rect.image.shape[:2]
        return (f"Rectified {len(px)} plane points -> {Path(image_path).name} ({w} x {h} px, gsd {gsd:g}) "
                f"+ {Path(world).name}; rms {rect.rms_object:.3g} on the plane, {rect.rms_pixels:.2f} px")

    def rectify_dialog(self) -> None:
        from PySide6.QtWidgets import QInputDialog

        gsd, ok = QInputDialog.getDouble(self, "Rectify plane", "Ground sample distance (object units per pixel):",
                                         self.suggested_gsd(), 1e-6, 1e6, 4)
        if not ok:
            return
        path, _ = QFileDialog.getSaveFileName(self, "Rectified image", "rectified.png",
                                              "PNG (*.png);;TIFF (*.tif);;JPEG (*.jpg)")
        if path:
            self.status.setText(self.rectify_to(path, gsd))

    # ---------------------------------------------------------------- table
    def _fill_table(self) -> None:
        self._filling = True
        try:
            self.table.setRowCount(len(self.points))
            residuals = self._residuals_by_id()
            for row, p in enumerate(self.points):
                res = residuals.get(p.id)
                xyz_text = [f"{v:.3f}" for v in p.xyz] if p.xyz is not None else list(p.typed)
                values = [p.id, f"{p.xy[0]:.2f}", f"{p.xy[1]:.2f}", *xyz_text,
                          *("" if res is None else f"{1000 * v:.1f}" for v in (res if res is not None else (None, None)))]
                for col, text in enumerate(values):
                    item = QTableWidgetItem(text)
                    if col in (1, 2, 6, 7):
                        item.setFlags(item.flags() & ~Qt.ItemFlag.ItemIsEditable)
                    if col > 0:
                        item.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                    self.table.setItem(row, col, item)
                if p.id == self.selected_id:
                    self.table.selectRow(row)
        finally:
            self._filling = False

    def _on_cell_changed(self, row: int, col: int) -> None:
        if self._filling or row >= len(self.points):
            return
        p = self.points[row]
        text = self.table.item(row, col).text().strip()
        message = ""
        if col == 0:
            if not text:
                message = f"Point {p.id}: an id must not be empty"
            elif text != p.id and self.point(text) is not None:
                message = f"Point {p.id}: the id {text!r} is already used"
            else:
                p.id = text
                if self.selected_id is not None and self.point(self.selected_id) is None:
                    self.selected_id = text
        elif col in (3, 4, 5):
            # the other two keep their exact values (the table shows them rounded)
            values = [repr(v) for v in p.xyz] if p.xyz is not None else list(p.typed)
            values[col - 3] = text
            p.typed = tuple(values)
            try:
                xyz = tuple(float(v) for v in values)
                p.xyz = xyz if all(math.isfinite(v) for v in xyz) else None
            except ValueError:
                p.xyz = None  # incomplete: the point waits for all three
            if p.xyz is None and all(values):
                message = f"Point {p.id}: X, Y, Z must be three finite numbers"
            elif p.xyz is None:
                message = f"Point {p.id}: waiting for {', '.join(n for n, v in zip('XYZ', values) if not v)}"
        self.recompute()
        if message:
            self.status.setText(message)

    def _on_table_selection(self) -> None:
        if self._filling:
            return
        rows = {i.row() for i in self.table.selectedItems()}
        if rows:
            row = min(rows)
            if row < len(self.points):
                self.selected_id = self.points[row].id
                self._update_markers()
                self.pane.ensure_visible(*self.points[row].xy)

    # ---------------------------------------------------------------- orientation
    def _control(self) -> tuple[list[ControlPoint], np.ndarray, np.ndarray]:
        usable = [p for p in self.points if p.xyz is not None]
        px = np.array([p.xy for p in usable], float).reshape(-1, 2)
        xyz = np.array([p.xyz for p in usable], float).reshape(-1, 3)
        film = film_from_pixels(px, self.pixel_size.value(), self.principal_point)
        return usable, film, xyz

    def _residuals_by_id(self) -> dict[str, np.ndarray]:
        sol = self.solution
        if not sol or sol.resection is None:
            return {}
        usable = [p for p in self.points if p.xyz is not None]
        if len(usable) != len(sol.resection.residuals):
            return {}
        return {p.id: r for p, r in zip(usable, sol.resection.residuals)}

    def recompute(self) -> None:
        """Re-orient from the current points and camera; update table, text and overlays."""
        usable, film, xyz = self._control()
        if len(usable) == 0:
            self.solution = PhotographOrientation.failed("too_few_points", "measure control points and type their X, Y, Z")
        else:
            self.solution = orient_photograph(film, xyz, self.focal.value())
        self._fill_table()
        self._update_markers()
        self._update_overlays()
        self.results.setPlainText(self.report_text())
        self._store_in_project()
        if not self.solution:
            self.status.setText(self.solution.error_message)
            self.status.setStyleSheet(f"color: {WARNING_COLOR.name()};")
        else:
            rms_px = self.solution.resection.rms_image / self.pixel_size.value()
            self.status.setText(f"Oriented from {len(usable)} control points, rms {rms_px:.3g} px")
            self.status.setStyleSheet("")
        self.oriented.emit(self.solution)

    def report_text(self) -> str:
        """The results panel: refined orientation first, then how it was reached, then the conventions."""
        sol = self.solution
        conventions = ["Conventions",
                       "  film: x right, y up, origin at the principal point [mm]",
                       "        x_film = (x - px) s,  y_film = -(y - py) s",
                       "  object: right-handed, Z up",
                       "  M = R3(kappa) R2(phi) R1(omega), object -> image",
                       "  x = -f m1.(X - XL) / m3.(X - XL), y likewise with m2"]
        if sol is None:
            return "\n".join(conventions)
        lines: list[str] = []
        if not sol:
            lines += textwrap.wrap(f"Not oriented: {sol.error_message}", 64, subsequent_indent="  ") + [""]
        fit, ap, res = sol.fit, sol.approximation, sol.resection
        if res:
            p, s = res.parameters, res.sigma
            lines += [f"Refined: collinearity resection, {len(res.residuals)} points, {res.iterations} iterations",
                      f"  omega {math.degrees(p[0]):11.5f}° ± {math.degrees(s[0]):.5f}°",
                      f"  phi   {math.degrees(p[1]):11.5f}° ± {math.degrees(s[1]):.5f}°",
                      f"  kappa {math.degrees(p[2]):11.5f}° ± {math.degrees(s[2]):.5f}°",
                      f"  XL {p[3]:.3f} ± {s[3]:.3f}",
                      f"  YL {p[4]:.3f} ± {s[4]:.3f}",
                      f"  ZL {p[5]:.3f} ± {s[5]:.3f}",
                      f"  rms image residual {1000 * res.rms_image:.2f} µm "
                      f"({res.rms_image / self.pixel_size.value():.3f} px)",
                      f"  sigma0 {1000 * res.sigma0:.2f} µm"]
            S = scheimpflug_line_on_plane(res.M, p[3:], float(np.asarray(self._control()[2])[0, 2]))
            if S is not None:
                (X, Y), (dx, dy) = S
                azimuth = math.degrees(math.atan2(dx, dy)) % 180.0
                lines += ["  Scheimpflug line S (control plane ∩ lens plane):",
                          f"    through X {X:.1f}, Y {Y:.1f}, azimuth {azimuth:.2f}° (image at infinity)"]
            lines.append("")
        if ap:
            o, p_, k = (math.degrees(v) for v in ap.parameters[:3])
            branch = " (vertical branch)" if ap.vertical else (" (XL, YL anchored on the PP)" if ap.anchored else "")
            lines += [f"Approximation from the 8 parameters and f{branch}",
                      f"  omega {o:11.5f}°   phi {p_:11.5f}°   kappa {k:11.5f}°",
                      f"  tilt  {math.degrees(ap.tilt):11.5f}°",
                      f"  XL {ap.XL:.3f}   YL {ap.YL:.3f}   ZL {ap.ZL:.3f}", ""]
        if fit:
            z_plane = float(self._control()[2][0, 2])
            c = fit.as_dict()
            lines += [f"8-parameter transformation, film mm -> plane ({int(sol.plane.sum())} points on Z = {z_plane:g})"]
            lines += ["  " + "   ".join(f"{k} = {c[k]:<12.6g}" for k in row).rstrip()
                      for row in (("a0", "a1", "a2"), ("b0", "b1", "b2"), ("c1", "c2"))]
            lines += [f"  rms {fit.rms_plane:.4g} on the plane, {1000 * fit.rms_image:.2f} µm in the image", ""]
        return "\n".join(lines + conventions)

    # ---------------------------------------------------------------- drawing
    def _update_markers(self) -> None:
        markers = []
        for p in self.points:
            kind = "tie" if p.xyz is not None else "pending"
            markers.append(Marker(p.xy[0], p.xy[1], kind, label=p.id, point_id=p.id, selected=(p.id == self.selected_id)))
        self.pane.set_markers(markers)

    def _update_overlays(self) -> None:
        size = self.pane.image_size
        sol = self.solution
        residuals = self._residuals_by_id()
        s = self.pixel_size.value()
        longest = max((float(np.hypot(*r)) for r in residuals.values()), default=0.0) / s  # px
        self.vector_factor = 1.0
        if size is None or not residuals:
            self.residual_item.setData([], [])
            self.scale_note.setText("")
        elif longest < NEGLIGIBLE_RESIDUAL_PX:
            # exact data: magnifying rounding noise to a visible length would only mislead
            self.residual_item.setData([], [])
            self.scale_note.setText(f"Residuals below {NEGLIGIBLE_RESIDUAL_PX:g} px: no vectors drawn")
        else:
            target = VECTOR_FRACTION * math.hypot(*size)
            self.vector_factor = nice_factor(target / longest)
            xs, ys = [], []
            for p in self.points:
                r = residuals.get(p.id)
                if r is None:
                    continue
                # film residual (dx right, dy up) -> pixels (dx right, dy down)
                d = pixel_offsets_from_film(self.vector_factor * np.asarray(r), s)[0]
                xs += [p.xy[0], p.xy[0] + d[0]]
                ys += [p.xy[1], p.xy[1] + d[1]]
            self.residual_item.setData(xs, ys)
            bar_um = 10.0 ** round(math.log10(max(1e-3, 1000 * longest * s)))
            self.scale_note.setText(
                f"Residual vectors × {self.vector_factor:g}: {bar_um:g} µm in the image is drawn "
                f"{self.vector_factor * bar_um / 1000 / s:.0f} px long; longest residual {1000 * longest * s:.1f} µm"
            )
        segment = None
        if size is not None and sol is not None and sol.fit:
            g = sol.fit.M_star[0]  # film line mapped to the plane's infinity (1.6.5)
            line = pixel_line_from_film_line(g, self.pixel_size.value(), self.principal_point)
            segment = line_segment_in_rectangle(line, *size)
        if segment is None:
            self.horizon_item.setData([], [])
        else:
            self.horizon_item.setData(segment[:, 0], segment[:, 1])
            note = self.scale_note.text()
            self.scale_note.setText((note + "   |   " if note else "") + "dashed yellow: vanishing line of the control plane")
        self.horizon_visible = segment is not None


class _Blocked:
    """Block the signals of some widgets for a ``with`` block."""

    def __init__(self, *widgets) -> None:
        self.widgets = widgets

    def __enter__(self) -> None:
        self.old = [w.blockSignals(True) for w in self.widgets]

    def __exit__(self, *exc) -> None:
        for w, old in zip(self.widgets, self.old):
            w.blockSignals(old)


def open_single_photo(main_window) -> SinglePhotoWindow:
    """Open (or raise) the single-photograph window of the workspace ``main_window``."""
    window = getattr(main_window, "single_photo_window", None)
    if window is None:
        side = "left"
        panes = getattr(main_window, "panes", {})
        if panes and panes.get("left") is not None and panes["left"].pyramid is None and panes.get("right") is not None \
                and panes["right"].pyramid is not None:
            side = "right"
        window = SinglePhotoWindow(main_window, side)
        window.setWindowFlag(Qt.WindowType.Window, True)
        main_window.single_photo_window = window
        window._adopt_project()  # opening the tool is no edit: nothing is pushed
    elif window._project_seen is not getattr(main_window, "project", None):
        window._adopt_project()
    window.show()
    window.raise_()
    window.activateWindow()
    return window
