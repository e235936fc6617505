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

The state — side, camera, control points — is a Qt-free :class:`~apdesk.project.single_photo.SinglePhotoModel`
kept in the project's ``"single_photo"`` section (saved with the project file); this window only shows it and
turns every user action into one command of :mod:`apdesk.commands.single_photo` on the workspace's undo stack,
so the workspace knows the project is modified and Undo/Redo (Ctrl+Z, Ctrl+Shift+Z in either window) take edits
back; opening the tool is no edit. A drag is one step, consecutive camera edits merge. The selection, the
half-typed X, Y, Z of a point and a drag in progress are the window's own.

Conventions (also in the results text): pixels x right, y down; film x right, y up, origin at
the principal point, mm: ``x_film = (x - px) s``, ``y_film = -(y - py) s``; object right-handed,
Z up; ``M = R3(kappa) R2(phi) R1(omega)`` object -> image; ``x = -f m1.(X-XL)/m3.(X-XL)``.

Fiducial interior orientation (the *Fiducials* tab): for a scanned photograph, measure the fiducial marks
(check *Measure fiducials*, then click each mark; the next calibrated mark still without a position is taken,
else a new ``F<n>``), type or import their calibrated film coordinates (``id,film_x,film_y`` or
``id,x,y,film_x,film_y``, :mod:`apdesk.io.fiducial_csv`) and choose *affine* or *projective*: the film coordinates
then come from that fit (residuals in µm in the table) and the principal point in the fiducial system, instead
of the pixel size and principal point. The control table's *plane* column says which points the 8-parameter
step took as the plane (*Mark plane* marks the selected point yourself; no marks: the robust best-fit plane).

Signals (of :class:`SinglePhotoWindow`)
---------------------------------------
oriented(object)
    Emitted after every re-orientation with the :class:`PhotographOrientation` (may test False).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QColor, QFont, QKeySequence, QUndoStack
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFileDialog, QFormLayout, QHBoxLayout, QHeaderView, QLabel,
                               QMainWindow, QMessageBox, QPlainTextEdit, QPushButton, QSplitter, QTableWidget,
                               QTableWidgetItem, QTabWidget, QVBoxLayout, QWidget)

from apdesk.commands.single_photo import (ChoosePhotographCommand, MeasureControlPointCommand,
                                          MeasureFiducialCommand, MoveControlPointCommand, RemoveControlPointCommand,
                                          RemoveFiducialCommand, RenameControlPointCommand,
                                          ReplaceControlPointsCommand, SetCameraCommand, SetFiducialFilmCommand,
                                          SetInteriorCommand, SetObjectCoordinatesCommand, SetPlanePointsCommand,
                                          SinglePhotoCommand, push_edit)
from apdesk.core.resection import PhotographOrientation
from apdesk.io.control_csv import OBJECT_COLUMNS, RESECTION_COLUMNS, read_control_csv, write_control_csv
from apdesk.io.errors import FormatError
from apdesk.io.fiducial_csv import read_fiducial_csv
from apdesk.project.single_photo import (INTERIOR_MODES, ControlPoint, SinglePhotoError, SinglePhotoModel,
                                         centred_principal_point, control_points_of_project, nice_factor,
                                         orientation_report, pixel_size_of_state, residual_drawing,
                                         residuals_by_id,
                                         vanishing_line_in_view)
from apdesk.export.pipeline import is_protected
from apdesk.qt.export_dialog import documents_dir
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.overlays import Marker
from apdesk.qt.window_layout import centre_on_screen, resize_within_screen

__all__ = ["SinglePhotoWindow", "open_single_photo", "ControlPoint", "nice_factor", "RESIDUAL_COLOR"]

COLUMNS = ("id", "x px", "y px", "X", "Y", "Z", "dx µm", "dy µm", "plane")
FIDUCIAL_COLUMNS = ("id", "x px", "y px", "film x mm", "film y mm", "dx µm", "dy µm")
#: Marker ids of fiducials start with this (control point ids are the others).
FIDUCIAL_MARKER_PREFIX = "fiducial:"
INTERIOR_LABELS = {"pixel": "Pixel size + principal point", "affine": "Fiducials, affine",
                   "projective": "Fiducials, projective"}
RESIDUAL_COLOR = QColor("#ff3b3b")
HORIZON_COLOR = QColor("#ffd54a")
WARNING_COLOR = QColor("#c45500")  # the status line when the photograph is not oriented

class SinglePhotoWindow(QMainWindow):
    """The single-photograph tool (see the module docstring)."""

    oriented = Signal(object)

    def __init__(self, main_window=None, side: str = "left") -> None:
        super().__init__(main_window)
        self.setWindowTitle("apdesk — single photograph")
        self.main_window = main_window
        self.selected_id: str | None = None
        self.vector_factor = 1.0
        self.horizon_visible = False
        self._filling = False
        self._typed: dict[str, tuple[str, str, str]] = {}  # X, Y, Z as typed while incomplete, by point id
        self._dragging: tuple[str, tuple[float, float]] | None = None  # a marker on its way (not an edit yet)
        self._dialog_folder: Path | None = None  # the folder last chosen in one of this tool's file dialogs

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
        self.btn_plane = QPushButton("Mark plane")
        self.btn_plane.setToolTip("Mark / unmark the selected point as a plane point of the 8-parameter step "
                                  "(no marks: the robust best-fit plane)")
        buttons.addWidget(self.btn_plane)

        # the fiducial interior orientation
        self.interior_box = QComboBox()
        for mode in INTERIOR_MODES:
            self.interior_box.addItem(INTERIOR_LABELS[mode], mode)
        self.pp_film_x = self._spin(0.0, -1000.0, 1000.0, 4, " mm")
        self.pp_film_y = self._spin(0.0, -1000.0, 1000.0, 4, " mm")
        fid_form = QFormLayout()
        fid_form.addRow("Interior orientation", self.interior_box)
        fid_form.addRow("Principal point x0", self.pp_film_x)
        fid_form.addRow("Principal point y0", self.pp_film_y)
        self.btn_measure_fiducials = QPushButton("Measure fiducials")
        self.btn_measure_fiducials.setCheckable(True)
        self.btn_measure_fiducials.setToolTip("While on, a click on the photograph measures the next fiducial mark")
        self.btn_import_fiducials = QPushButton("Import fiducials CSV…")
        self.btn_import_fiducials.setToolTip("id,film_x,film_y (calibration certificate) or id,x,y,film_x,film_y")
        self.btn_remove_fiducial = QPushButton("Remove fiducial")
        fid_buttons = QHBoxLayout()
        for b in (self.btn_measure_fiducials, self.btn_import_fiducials, self.btn_remove_fiducial):
            fid_buttons.addWidget(b)
        self.fiducial_table = QTableWidget(0, len(FIDUCIAL_COLUMNS))
        self.fiducial_table.setHorizontalHeaderLabels(FIDUCIAL_COLUMNS)
        self.fiducial_table.verticalHeader().setVisible(False)
        self.fiducial_table.setSelectionBehavior(QTableWidget.SelectionBehavior.SelectRows)
        self.fiducial_table.setSelectionMode(QTableWidget.SelectionMode.SingleSelection)
        self.fiducial_table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.Stretch)
        self.fiducial_status = QLabel("")
        self.fiducial_status.setWordWrap(True)
        self._typed_film: dict[str, tuple[str, str]] = {}
        self.selected_fiducial: str | None = None

        control_tab = QWidget()
        cv = QVBoxLayout(control_tab)
        cv.setContentsMargins(0, 0, 0, 0)
        cv.addLayout(buttons)
        cv.addWidget(self.table)
        fiducial_tab = QWidget()
        fv = QVBoxLayout(fiducial_tab)
        fv.setContentsMargins(0, 0, 0, 0)
        fv.addLayout(fid_form)
        fv.addLayout(fid_buttons)
        fv.addWidget(self.fiducial_table)
        fv.addWidget(self.fiducial_status)
        self.tabs = QTabWidget()
        self.tabs.addTab(control_tab, "Control points")
        self.tabs.addTab(fiducial_tab, "Fiducials")

        right = QWidget()
        rv = QVBoxLayout(right)
        rv.addLayout(form)
        rv.addWidget(self.tabs, 2)
        rv.addWidget(self.status)
        rv.addWidget(self.results, 3)

        splitter = QSplitter(Qt.Orientation.Horizontal)
        splitter.addWidget(left)
        splitter.addWidget(right)
        splitter.setSizes([900, 560])
        self.setCentralWidget(splitter)
        resize_within_screen(self, 1480, 900)

        self.pane.clicked.connect(self._on_clicked)
        self.pane.point_clicked.connect(self._on_marker_clicked)
        self.pane.point_dragged.connect(self._on_dragged)
        self.side_box.currentTextChanged.connect(self.choose_side)
        self.focal.valueChanged.connect(lambda v: self._edit(SetCameraCommand(self.model, focal_mm=v)))
        self.pixel_size.valueChanged.connect(lambda v: self._edit(SetCameraCommand(self.model, pixel_size_mm=v)))
        self.pp_x.valueChanged.connect(lambda v: self._edit(SetCameraCommand(
            self.model, principal_point_px=(v, self.model.state.principal_point_px[1]))))
        self.pp_y.valueChanged.connect(lambda v: self._edit(SetCameraCommand(
            self.model, principal_point_px=(self.model.state.principal_point_px[0], v))))
        self.table.cellChanged.connect(self._on_cell_changed)
        self.table.itemSelectionChanged.connect(self._on_table_selection)
        self.btn_project.clicked.connect(self.load_from_project)
        self.btn_import.clicked.connect(self.import_dialog)
        self.btn_save.clicked.connect(self.save_dialog)
        self.btn_remove.clicked.connect(self.remove_selected)
        self.btn_rectify.clicked.connect(self.rectify_dialog)
        self.btn_plane.clicked.connect(self.toggle_plane_mark)
        self.interior_box.currentIndexChanged.connect(
            lambda _i: self._edit(SetInteriorCommand(self.model, self.interior_box.currentData())))
        self.pp_film_x.valueChanged.connect(lambda v: self._edit(SetInteriorCommand(
            self.model, principal_point_film_mm=(v, self.model.state.principal_point_film_mm[1]))))
        self.pp_film_y.valueChanged.connect(lambda v: self._edit(SetInteriorCommand(
            self.model, principal_point_film_mm=(self.model.state.principal_point_film_mm[0], v))))
        self.btn_import_fiducials.clicked.connect(self.import_fiducials_dialog)
        self.btn_remove_fiducial.clicked.connect(self.remove_selected_fiducial)
        self.fiducial_table.cellChanged.connect(self._on_fiducial_cell_changed)
        self.fiducial_table.itemSelectionChanged.connect(self._on_fiducial_selection)
        # follow the workspace: another document, or a newly loaded photograph
        workspace = getattr(main_window, "workspace", None)
        if workspace is not None:
            workspace.events.project_changed.connect(self._on_project_changed)
        images_ready = getattr(main_window, "images_ready", None)
        if images_ready is not None:
            images_ready.connect(self._show_workspace_image)
        pyramid, _ = self._workspace_image(side)
        self.model = SinglePhotoModel(self._workspace_project(), side, self._size_of(pyramid))
        self.model.changed.connect(self._show_model)
        stack = self._undo_stack()
        if stack is not None:  # the workspace's history: Ctrl+Z works in this window too
            for make, text, key in ((stack.createUndoAction, "&Undo", QKeySequence.StandardKey.Undo),
                                    (stack.createRedoAction, "&Redo", QKeySequence.StandardKey.Redo)):
                action = make(self, text)
                action.setShortcut(key)
                self.addAction(action)
        self._show_model()

    @staticmethod
    def _spin(value: float, lo: float, hi: float, decimals: int, suffix: str) -> QDoubleSpinBox:
        box = QDoubleSpinBox()
        box.setRange(lo, hi)
        box.setDecimals(decimals)
        box.setValue(value)
        box.setSuffix(suffix)
        box.setKeyboardTracking(False)
        return box


    # ---------------------------------------------------------------- the model, shown
    def state(self) -> dict:
        """The model's state as saved in the project's ``"single_photo"`` section."""
        return self.model.state.to_section()

    @property
    def side(self) -> str:
        return self.model.state.side

    @property
    def points(self) -> list[ControlPoint]:
        return list(self.model.state.points)

    @property
    def solution(self) -> PhotographOrientation:
        return self.model.solution

    @property
    def principal_point(self) -> tuple[float, float]:
        return self.model.state.principal_point_px

    def point(self, point_id: str) -> ControlPoint | None:
        return self.model.state.point(point_id)

    def _show_model(self) -> None:
        """Show the model's state: camera boxes, photograph, table, markers, overlays, results, status."""
        state = self.model.state
        with _Blocked(self.side_box, self.focal, self.pixel_size, self.pp_x, self.pp_y, self.interior_box,
                      self.pp_film_x, self.pp_film_y):
            self.side_box.setCurrentText(state.side)
            self.focal.setValue(state.focal_mm)
            self.pixel_size.setValue(state.pixel_size_mm)
            self.pp_x.setValue(state.principal_point_px[0])
            self.pp_y.setValue(state.principal_point_px[1])
            self.interior_box.setCurrentIndex(INTERIOR_MODES.index(state.interior))
            self.pp_film_x.setValue(state.principal_point_film_mm[0])
            self.pp_film_y.setValue(state.principal_point_film_mm[1])
        by_pixels = state.interior == "pixel"
        for box in (self.pixel_size, self.pp_x, self.pp_y):
            box.setEnabled(by_pixels)
        for box in (self.pp_film_x, self.pp_film_y):
            box.setEnabled(not by_pixels)
        if self.selected_fiducial is not None and state.fiducial(self.selected_fiducial) is None:
            self.selected_fiducial = None
        self._typed_film = {i: t for i, t in self._typed_film.items()
                            if (f := state.fiducial(i)) is not None and f.film is None}
        self._fill_fiducial_table()
        self._show_workspace_image()
        if self.selected_id is not None and state.point(self.selected_id) is None:
            self.selected_id = None
        self._typed = {i: t for i, t in self._typed.items() if (p := state.point(i)) is not None and p.xyz is None}
        self._dragging = None
        self._fill_table()
        self._update_markers()
        self._update_overlays()
        solution = self.model.solution
        self.results.setPlainText(orientation_report(state, solution))
        if not solution:
            self.status.setText(solution.error_message)
            self.status.setStyleSheet(f"color: {WARNING_COLOR.name()};")
        else:
            rms_px = solution.resection.rms_image / pixel_size_of_state(state)
            self.status.setText(f"Oriented from {len(state.usable_points())} control points, rms {rms_px:.3g} px")
            self.status.setStyleSheet("")
        self.oriented.emit(solution)

    def _edit(self, command: SinglePhotoCommand) -> bool:
        """Do one edit (one undo step on the workspace's stack); False when it changed nothing."""
        if self.model.project is not self._workspace_project():  # the workspace opened another document
            self.follow_workspace()
            return False
        return push_edit(self._undo_stack(), command)

    def _try(self, make: Callable[[], SinglePhotoCommand]) -> bool:
        """Build a command with ``make()`` and do it; an edit the state refuses is told on the status line."""
        try:
            command = make()
        except SinglePhotoError as exc:
            self._fill_table()  # put back what the table shows
            self.status.setText(exc.message)
            return False
        return self._edit(command)

    # ---------------------------------------------------------------- the workspace
    def _workspace_project(self):
        return getattr(self.main_window, "project", None)

    def _undo_stack(self) -> QUndoStack | None:
        stack = getattr(self.main_window, "undo_stack", None)
        return stack if isinstance(stack, QUndoStack) else None

    def _workspace_image(self, side: str):
        mw = self.main_window
        if mw is not None and hasattr(mw, "panes") and side in mw.panes:
            return mw.panes[side].pyramid, mw.panes[side].path
        return None, None

    @staticmethod
    def _size_of(pyramid) -> tuple[int, int] | None:
        return None if pyramid is None else (pyramid.width, pyramid.height)

    def _show_workspace_image(self) -> None:
        """Show the workspace's photograph of this side (it may have been (re)loaded); the camera is kept."""
        if self.main_window is None:
            return
        pyramid, path = self._workspace_image(self.side)
        if pyramid is not self.pane.pyramid or self.pane.side != self.side:
            self.pane.side = self.side
            self.pane.set_pyramid(pyramid, path)
            self._update_markers()
            self._update_overlays()

    def _on_project_changed(self, _project) -> None:
        self.follow_workspace()
        # the workspace empties or reloads its panes after telling: show their photograph once it has
        QTimer.singleShot(0, self._show_workspace_image)

    def follow_workspace(self) -> None:
        """Show the workspace's current project: its saved section, else its control points (writes nothing)."""
        pyramid, _ = self._workspace_image(self.side)
        self.model.adopt(self._workspace_project(), self.side, self._size_of(pyramid))

    # ---------------------------------------------------------------- image and camera
    def choose_side(self, side: str) -> None:
        """Switch photograph (one undo step): its control points from the project replace the others, whose
        pixel coordinates belong to the other image; its principal point at the image centre."""
        if side == self.side:
            return
        pyramid, _ = self._workspace_image(side)
        found = control_points_of_project(self.model.project, side)
        self._edit(ChoosePhotographCommand(self.model, side, found, centred_principal_point(self._size_of(pyramid))))
        note = self.status.text() if not self.solution else ""
        self.status.setText(f"{side.capitalize()} photograph: {len(found)} control points from the project"
                            + (f". {note}" if note else ""))

    def set_image(self, image: np.ndarray, path: Path | None = None) -> None:
        """Show an image array (for use without a workspace, and in tests); the principal point at its centre."""
        self.pane.set_image_array(image, path)
        centre = centred_principal_point((image.shape[1], image.shape[0]))
        if not self._edit(SetCameraCommand(self.model, principal_point_px=centre)):
            self._update_overlays()

    def set_camera(self, focal: float, pixel_size: float, principal_point: tuple[float, float]) -> None:
        self._edit(SetCameraCommand(self.model, focal, pixel_size, principal_point))

    # ---------------------------------------------------------------- points
    def add_point(self, xy: tuple[float, float], xyz=None, point_id: str | None = None) -> ControlPoint | None:
        """Measure a control point at ``xy`` (new, or the point ``point_id`` moved there) and select it."""
        command = MeasureControlPointCommand(self.model, xy, point_id, xyz)
        previous, self.selected_id = self.selected_id, command.point_id
        if not self._edit(command):
            self.selected_id = previous
        return self.point(command.point_id)

    def set_points(self, points: list[ControlPoint]) -> None:
        self.selected_id = None
        self._try(lambda: ReplaceControlPointsCommand(self.model, self.model.state.with_points(points)))

    def remove_selected(self) -> None:
        if self.selected_id is not None:
            self._try(lambda: RemoveControlPointCommand(self.model, self.selected_id))

    def select(self, point_id: str | None) -> None:
        self.selected_id = point_id
        self._fill_table()
        self._update_markers()

    def _on_clicked(self, _side: str, x: float, y: float) -> None:
        if self.pane.image_size is None:
            return
        if self.btn_measure_fiducials.isChecked():
            self.measure_fiducial((x, y))
            return
        point = self.add_point((x, y))
        if point is not None:
            self.status.setText(f"Point {point.id} measured: type its X, Y, Z in the table")

    def _on_dragged(self, _side: str, point_id: str, x: float, y: float, finished: bool) -> None:
        if point_id.startswith(FIDUCIAL_MARKER_PREFIX):
            fid = point_id[len(FIDUCIAL_MARKER_PREFIX):]
            if finished:
                self._dragging = None
                if not self._try(lambda: MeasureFiducialCommand(self.model, (x, y), fid)):
                    self._update_markers()
            else:
                self._dragging = (point_id, (x, y))
                self._update_markers()
            return
        if self.point(point_id) is None:
            return
        if finished:
            self._dragging = None
            if not self._try(lambda: MoveControlPointCommand(self.model, point_id, (x, y))):
                self._update_markers()
        else:
            self._dragging = (point_id, (x, y))
            self._update_markers()

    def load_from_project(self) -> None:
        """Control points of the workspace project measured in this photograph (replacing those of the same id)."""
        if self.model.project is None:
            return
        found = control_points_of_project(self.model.project, self.side)
        self._try(lambda: ReplaceControlPointsCommand(self.model, self.model.state.merged(found),
                                                      "control points from the project"))
        self.status.setText(f"{len(found)} control points from the project")

    def import_csv(self, path: str) -> str:
        """Import ``id,x,y,X,Y,Z`` (points) or ``id,X,Y,Z`` (object coordinates by id); returns a message."""
        try:
            table = read_control_csv(path, (RESECTION_COLUMNS, OBJECT_COLUMNS))
        except FormatError as exc:
            return exc.message
        state = self.model.state
        if table.columns == RESECTION_COLUMNS:
            new = state.with_measured_control(table.ids, table.values)
            message = f"{len(table)} points imported"
        else:
            new, unknown = state.with_object_coordinates(table.ids, table.values)
            message = f"object coordinates of {len(table) - len(unknown)} points imported"
            if unknown:
                message += f"; not measured yet: {', '.join(unknown[:8])}"
        self._edit(ReplaceControlPointsCommand(self.model, new, "import control points"))
        return message

    # ---- where the file dialogs open ------------------------------------------------------------
    def dialog_path(self, name: str = "", saving: bool = False) -> str:
        """Where this tool's file dialogs open, with ``name`` filled in.

        The folder last chosen in this tool; else next to the project, else next to the photograph shown, else
        the home folder. A save never proposes apdesk's bundled demo data or code (those are not written into,
        as the export's guard says): Documents instead.
        """
        project = self.model.project
        candidates = [self._dialog_folder, project.path, project.images.get(self.side)]
        folders = [Path(c) if c is self._dialog_folder else Path(c).parent for c in candidates if c is not None]
        base = next((f for f in folders if f.is_dir()), Path.home())
        if saving and is_protected(base):
            base = documents_dir()
        return str(base / name) if name else str(base)

    def remember_dialog_folder(self, chosen: str) -> None:
        """The next dialog of this tool opens where the user just chose ``chosen``."""
        self._dialog_folder = Path(chosen).parent

    def import_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import control points", self.dialog_path(),
                                              "CSV (*.csv *.txt);;All files (*)")
        if path:
            self.remember_dialog_folder(path)
            self.status.setText(self.import_csv(path))

    def save_csv(self, path: str) -> None:
        """Write ``id,x,y,X,Y,Z`` atomically (points without object coordinates are skipped).

        Raises
        ------
        FormatError
            When the file cannot be written (the old file is then intact).
        """
        done = self.model.state.usable_points()
        write_control_csv(path, [p.id for p in done], np.array([(*p.xy, *p.xyz) for p in done], float).reshape(-1, 5))

    def save_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save control points", self.dialog_path("control.csv", saving=True),
                                              "CSV (*.csv)")
        if path:
            self.remember_dialog_folder(path)
            try:
                self.save_csv(path)
            except FormatError as exc:
                QMessageBox.warning(self, "apdesk", exc.message)

    # ---------------------------------------------------------------- fiducials and the plane
    def _on_marker_clicked(self, _side: str, marker_id: str) -> None:
        if marker_id.startswith(FIDUCIAL_MARKER_PREFIX):
            self.selected_fiducial = marker_id[len(FIDUCIAL_MARKER_PREFIX):]
            self._fill_fiducial_table()
            self._update_markers()
        else:
            self.select(marker_id)

    def measure_fiducial(self, xy: tuple[float, float], fiducial_id: str | None = None) -> str | None:
        """Measure a fiducial mark at ``xy`` (the next one waiting, or ``fiducial_id``); returns its id."""
        command = MeasureFiducialCommand(self.model, xy, fiducial_id)
        if not self._edit(command):
            return None
        self.selected_fiducial = command.fiducial_id
        self._fill_fiducial_table()
        self._update_markers()
        waiting = [f.id for f in self.model.state.fiducials if f.xy is None]
        after = f"; next: {waiting[0]}" if waiting else "; type its film coordinates or import the calibration"
        self.fiducial_status.setText(f"Fiducial {command.fiducial_id} measured at ({xy[0]:.2f}, {xy[1]:.2f}) px"
                                     + (after if waiting or self.model.state.fiducial(command.fiducial_id).film is None
                                        else ""))
        return command.fiducial_id

    def import_fiducials(self, path: str) -> str:
        """Import ``id,film_x,film_y`` or ``id,x,y,film_x,film_y``; returns a message."""
        try:
            table = read_fiducial_csv(path)
        except FormatError as exc:
            return exc.message
        self._edit(ReplaceControlPointsCommand(self.model, self.model.state.with_fiducial_rows(
            table.ids, table.values, table.columns), "import fiducials"))
        what = "calibrated film coordinates" if "x" not in table.columns else "measured and calibrated coordinates"
        return f"{what} of {len(table)} fiducials imported"

    def import_fiducials_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import fiducials", self.dialog_path(),
                                              "CSV (*.csv *.txt);;All files (*)")
        if path:
            self.remember_dialog_folder(path)
            self.fiducial_status.setText(self.import_fiducials(path))

    def set_interior(self, interior: str, principal_point_film_mm: tuple[float, float] | None = None) -> None:
        self._edit(SetInteriorCommand(self.model, interior, principal_point_film_mm))

    def remove_selected_fiducial(self) -> None:
        if self.selected_fiducial is not None:
            self._try(lambda: RemoveFiducialCommand(self.model, self.selected_fiducial))

    def toggle_plane_mark(self) -> None:
        """Mark the selected control point as a plane point, or unmark it (one undo step)."""
        if self.selected_id is None:
            return
        marks = list(self.model.state.plane_points)
        marks = [m for m in marks if m != self.selected_id] if self.selected_id in marks else marks + [self.selected_id]
        self._edit(SetPlanePointsCommand(self.model, marks))

    def _fill_fiducial_table(self) -> None:
        state = self.model.state
        fit = state.fiducial_fit()
        residuals = {}
        if fit:
            done = [f.id for f in state.fiducials if f.complete]
            residuals = dict(zip(done, fit.residuals_um))
        self._filling = True
        try:
            self.fiducial_table.setRowCount(len(state.fiducials))
            for row, f in enumerate(state.fiducials):
                film = [f"{v:.4f}" for v in f.film] if f.film is not None else list(self._typed_film.get(f.id, ("", "")))
                res = residuals.get(f.id)
                values = [f.id, *(("", "") if f.xy is None else (f"{v:.2f}" for v in f.xy)), *film,
                          *(("", "") if res is None else (f"{v:.2f}" for v in res))]
                for col, text in enumerate(values):
                    item = QTableWidgetItem(text)
                    if col not in (3, 4):
                        item.setFlags(item.flags() & ~Qt.ItemFlag.ItemIsEditable)
                    if col > 0:
                        item.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                    self.fiducial_table.setItem(row, col, item)
                if f.id == self.selected_fiducial:
                    self.fiducial_table.selectRow(row)
        finally:
            self._filling = False
        if fit is None:
            self.fiducial_status.setText(self.fiducial_status.text() if state.fiducials else
                                         "Import the calibrated film coordinates, then measure the marks")
        elif not fit:
            self.fiducial_status.setText(fit.error_message)
        else:
            sx, sy = fit.pixel_size_um
            self.fiducial_status.setText(f"{fit.model.capitalize()} from {len(residuals)} fiducials: rms "
                                         f"{fit.rms_um:.2f} µm, sigma0 {fit.sigma0_um:.2f} µm; pixel "
                                         f"{sx:.3f} x {sy:.3f} µm")

    def _on_fiducial_cell_changed(self, row: int, col: int) -> None:
        fiducials = self.model.state.fiducials
        if self._filling or row >= len(fiducials) or col not in (3, 4):
            return
        f = fiducials[row]
        values = [repr(v) for v in f.film] if f.film is not None else list(self._typed_film.get(f.id, ("", "")))
        values[col - 3] = self.fiducial_table.item(row, col).text().strip()
        try:
            film = tuple(float(v) for v in values)
            film = film if all(math.isfinite(v) for v in film) else None
        except ValueError:
            film = None
        if film is None:
            self._typed_film[f.id] = (values[0], values[1])
            self.fiducial_status.setText(f"Fiducial {f.id}: film x and y must be two finite numbers")
            return
        self._try(lambda: SetFiducialFilmCommand(self.model, f.id, film))

    def _on_fiducial_selection(self) -> None:
        if self._filling:
            return
        rows = {i.row() for i in self.fiducial_table.selectedItems()}
        fiducials = self.model.state.fiducials
        if rows and min(rows) < len(fiducials):
            f = fiducials[min(rows)]
            self.selected_fiducial = f.id
            self._update_markers()
            if f.xy is not None:
                self.pane.ensure_visible(*f.xy)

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

    def rectify_to(self, path: str, gsd: float) -> str:
        """Rectify onto the control plane and write ``path`` + world file; returns a message."""
        from apdesk.export.rectify import rectify_plane, write_rectification

        image = self._image_pixels()
        if image is None:
            return "no photograph to rectify"
        px, xy = self.model.state.plane_control()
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
                                         self.model.state.suggested_gsd(), 1e-6, 1e6, 4)
        if not ok:
            return
        path, _ = QFileDialog.getSaveFileName(self, "Rectified image", self.dialog_path("rectified.png", saving=True),
                                              "PNG (*.png);;TIFF (*.tif);;JPEG (*.jpg)")
        if path:
            self.remember_dialog_folder(path)
            self.status.setText(self.rectify_to(path, gsd))

    # ---------------------------------------------------------------- table
    def _fill_table(self) -> None:
        self._filling = True
        try:
            points = self.model.state.points
            self.table.setRowCount(len(points))
            residuals = residuals_by_id(self.model.state, self.model.solution)
            on_plane = self._plane_ids()
            marked = set(self.model.state.plane_points)
            for row, p in enumerate(points):
                res = residuals.get(p.id)
                xyz_text = [f"{v:.3f}" for v in p.xyz] if p.xyz is not None else list(self._typed.get(p.id, ("",) * 3))
                plane = "marked" if p.id in marked else ("yes" if p.id in on_plane else "")
                values = [p.id, f"{p.xy[0]:.2f}", f"{p.xy[1]:.2f}", *xyz_text,
                          *(("", "") if res is None else (f"{1000 * v:.1f}" for v in res)), plane]
                for col, text in enumerate(values):
                    item = QTableWidgetItem(text)
                    if col in (1, 2, 6, 7, 8):
                        item.setFlags(item.flags() & ~Qt.ItemFlag.ItemIsEditable)
                    if col > 0:
                        item.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                    self.table.setItem(row, col, item)
                if p.id == self.selected_id:
                    self.table.selectRow(row)
        finally:
            self._filling = False

    def _plane_ids(self) -> set[str]:
        """Ids of the control points the 8-parameter step took as the plane."""
        solution = self.model.solution
        if solution.control_plane is None:
            return set()
        usable = self.model.state.usable_points()
        mask = solution.control_plane.mask
        return {p.id for p, on in zip(usable, mask) if on} if len(mask) == len(usable) else set()

    def _on_cell_changed(self, row: int, col: int) -> None:
        points = self.model.state.points
        if self._filling or row >= len(points):
            return
        p = points[row]
        text = self.table.item(row, col).text().strip()
        if col == 0:
            if text == p.id:
                return
            was_selected = self.selected_id == p.id
            if was_selected:
                self.selected_id = text.strip()
            if not self._try(lambda: RenameControlPointCommand(self.model, p.id, text)) and was_selected:
                self.select(p.id)
            return
        if col not in (3, 4, 5):
            return
        # the other two keep their exact values (the table shows them rounded)
        values = [repr(v) for v in p.xyz] if p.xyz is not None else list(self._typed.get(p.id, ("",) * 3))
        values[col - 3] = text
        try:
            xyz = tuple(float(v) for v in values)
            xyz = xyz if all(math.isfinite(v) for v in xyz) else None
        except ValueError:
            xyz = None  # incomplete: the point waits for all three
        if xyz is None:
            self._typed[p.id] = tuple(values)
        if not self._try(lambda: SetObjectCoordinatesCommand(self.model, p.id, xyz)):
            self._fill_table()  # nothing changed in the model: show what was typed
        if xyz is None and all(values):
            self.status.setText(f"Point {p.id}: X, Y, Z must be three finite numbers")
        elif xyz is None:
            self.status.setText(f"Point {p.id}: waiting for {', '.join(n for n, v in zip('XYZ', values) if not v)}")

    def _on_table_selection(self) -> None:
        if self._filling:
            return
        rows = {i.row() for i in self.table.selectedItems()}
        points = self.model.state.points
        if rows and min(rows) < len(points):
            point = points[min(rows)]
            self.selected_id = point.id
            self._update_markers()
            self.pane.ensure_visible(*point.xy)

    # ---------------------------------------------------------------- drawing
    def _update_markers(self) -> None:
        markers = []
        for p in self.model.state.points:
            x, y = self._dragging[1] if self._dragging and self._dragging[0] == p.id else p.xy
            kind = "tie" if p.xyz is not None else "pending"
            markers.append(Marker(x, y, kind, label=p.id, point_id=p.id, selected=(p.id == self.selected_id)))
        for f in self.model.state.fiducials:
            if f.xy is None:
                continue
            key = FIDUCIAL_MARKER_PREFIX + f.id
            x, y = self._dragging[1] if self._dragging and self._dragging[0] == key else f.xy
            markers.append(Marker(x, y, "basic", label=f.id, point_id=key, selected=(f.id == self.selected_fiducial)))
        self.pane.set_markers(markers)

    def _update_overlays(self) -> None:
        drawing = residual_drawing(self.model.state, self.model.solution, self.pane.image_size)
        self.vector_factor = drawing.factor
        self.residual_item.setData(drawing.xy[:, 0], drawing.xy[:, 1])
        segment = vanishing_line_in_view(self.model.state, self.model.solution, self.pane.image_size)
        self.horizon_visible = segment is not None
        notes = [drawing.note] if drawing.note else []
        if segment is None:
            self.horizon_item.setData([], [])
        else:
            self.horizon_item.setData(segment[:, 0], segment[:, 1])
            notes.append("dashed yellow: vanishing line of the control plane")
        self.scale_note.setText("   |   ".join(notes))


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
        window = SinglePhotoWindow(main_window, side)  # opening the tool is no edit: nothing is pushed
        window.setWindowFlag(Qt.WindowType.Window, True)
        centre_on_screen(window)
        main_window.single_photo_window = window
    elif window.model.project is not getattr(main_window, "project", None):
        window.follow_workspace()
    window.show()
    window.raise_()
    window.activateWindow()
    return window
