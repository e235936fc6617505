"""The points table: every measured point with its pixel coordinates and residuals.

:class:`PointsTableModel` is a ``QAbstractTableModel`` over the project of a
:class:`~apdesk.project.workspace.Workspace`; it listens to the project's events and
updates narrowly, and shows the residuals and mis-click flags the workspace derived from its
solution (the table computes no diagnostic). Edits typed into the table (id, role, coordinates, the
check-point box) become undo commands on the window's ``QUndoStack``; input the
project refuses changes nothing and is reported through ``edit_refused``.

:class:`PointsTableView` adds sorting (numeric for coordinates and residuals, natural
for ids), row selection by point id in both directions without feedback loops, and
the Delete key.

Signals
-------
PointsTableModel.edit_refused(str)
    A typed edit was refused; the message says why (for the status bar).
PointsTableView.point_selected(str)
    The user selected a row (the point id); not emitted by :meth:`select_point`.
PointsTableView.message(str)
    Re-emits the model's refusals.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from PySide6.QtCore import QAbstractTableModel, QItemSelectionModel, QModelIndex, QSortFilterProxyModel, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetricsF, QKeySequence, QUndoStack
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QTableView, QWidget

from apdesk.commands.points import (
    MovePointCommand,
    RemovePointsCommand,
    RenamePointCommand,
    SetCheckCommand,
    SetRoleCommand,
    push_edit,
)
from apdesk.project.model import BASIC_ROLES, Point, Project
from apdesk.project.workspace import Workspace
from apdesk.qt.overlays import COLORS as MARKER_COLORS
from apdesk.qt.results_panel import format_number

__all__ = ["PointsTableModel", "PointsTableView", "residuals_from_solution", "COLUMNS"]

#: (key, header, tooltip) of each column.
COLUMNS = (
    ("id", "ID", "Point id (editable)"),
    ("role", "Role", "Basic point G0..G3, empty for a homologous (tie) point (editable)"),
    ("left_x", "Left x", "Pixel x in the left image (editable)"),
    ("left_y", "Left y", "Pixel y in the left image (editable)"),
    ("right_x", "Right x", "Pixel x in the right image (editable)"),
    ("right_y", "Right y", "Pixel y in the right image (editable)"),
    ("res_left", "Res. left [px]", "Distance of the left point from its epipolar line, pixels"),
    ("res_right", "Res. right [px]", "Distance of the right point from its epipolar line, pixels"),
    ("flags", "Check · flags", "Tick: check point (excluded from the solve, residual still shown); "
                               "large residual (re-fitted without the point)"),
)
COL = {key: k for k, (key, _, _) in enumerate(COLUMNS)}
#: The ID column grows with the longest id up to this width (px); longer ids are elided, their tooltip whole.
MAX_ID_COLUMN_PX = 260
_COORD = {COL["left_x"]: ("left", 0), COL["left_y"]: ("left", 1),
          COL["right_x"]: ("right", 0), COL["right_y"]: ("right", 1)}
_RESIDUAL = {COL["res_left"]: 0, COL["res_right"]: 1}

#: Qt role giving the numeric sort key of a cell.
SORT_ROLE = Qt.ItemDataRole.UserRole + 1
#: Qt role giving the point id of a row (any column).
ID_ROLE = Qt.ItemDataRole.UserRole + 2

# Readable on the light and on the dark palette alike.
_LARGE_BG = QColor(196, 52, 40)
_LARGE_FG = QColor(255, 255, 255)
#: Fill of a ticked check-point box: the check-point marker colour.
_CHECK_COLOUR = MARKER_COLORS["check"].name()


def _finite_or_none(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def residuals_from_solution(solution: Any) -> dict[str, tuple[float | None, float | None]]:
    """Per-point epipolar residuals ``{id: (left_px, right_px)}`` of a :class:`StereoSolution`.

    From ``residual_ids`` / ``residual_left_px`` / ``residual_right_px`` (check points
    included). Non-finite values become ``None``; an unsolved or failed solution gives ``{}``.
    """
    if solution is None or not bool(solution):
        return {}
    ids = getattr(solution, "residual_ids", None) or []
    left = getattr(solution, "residual_left_px", None)
    right = getattr(solution, "residual_right_px", None)
    if left is None or right is None:
        return {}
    try:  # one numpy pass (a solution of 5,000 points arrives on every click)
        lv, rv = np.asarray(left, dtype=float).ravel(), np.asarray(right, dtype=float).ravel()
    except (TypeError, ValueError):
        return {str(pid): (_finite_or_none(dl), _finite_or_none(dr)) for pid, dl, dr in zip(ids, left, right)}
    lf, rf = np.isfinite(lv).tolist(), np.isfinite(rv).tolist()
    return {str(pid): (dl if fl else None, dr if fr else None)
            for pid, dl, fl, dr, fr in zip(ids, lv.tolist(), lf, rv.tolist(), rf)}


def _natural_key(text: str) -> tuple:
    """``"2" < "10" < "a2" < "a10"``: digits compare as numbers."""
    return tuple((0, int(t), "") if t.isdigit() else (1, 0, t.lower()) for t in re.findall(r"\d+|\D+", text))


class PointsTableModel(QAbstractTableModel):
    """Table model over a workspace's points (one row per point, project order).

    Parameters
    ----------
    workspace : Workspace
        Its project gives the rows, its solution the residuals, its mis-click check the flags.
    undo_stack : QUndoStack
        Every edit typed into the table is pushed here as an undo command.
    """

    edit_refused = Signal(str)

    def __init__(self, workspace: Workspace, undo_stack: QUndoStack, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        self.undo_stack = undo_stack
        self._project: Project | None = None
        self._rows: list[Point] = []
        self._row_of: dict[str, int] = {}
        # the residuals of the solution shown, built when first read (the table paints after the panes)
        self._residual_solution: Any = None
        self._residual_table: dict[str, tuple[float | None, float | None]] | None = {}
        # the rows' order: project order (column -1) or sorted by a column, see sort()
        self._sort_column = -1
        self._sort_order = Qt.SortOrder.AscendingOrder
        self._keys: list = []  # the sort key of each row while sorted
        workspace.events.project_changed.connect(self._on_project_changed)
        workspace.events.solution_changed.connect(self._on_solution_changed)
        self._on_project_changed(workspace.project)
        self._on_solution_changed(workspace.solution)

    @property
    def project(self) -> Project:
        return self.workspace.project

    # ---- workspace and project events ----------------------------------------------
    def detach(self) -> None:
        """Stop listening to the workspace and its project (before the model is thrown away)."""
        self.workspace.events.project_changed.disconnect(self._on_project_changed)
        self.workspace.events.solution_changed.disconnect(self._on_solution_changed)
        if self._project is not None:
            self._project.events.points_changed.disconnect(self._on_points_changed)

    def _on_project_changed(self, project: Project) -> None:
        if self._project is not None:
            self._project.events.points_changed.disconnect(self._on_points_changed)
        self._project = project
        project.events.points_changed.connect(self._on_points_changed)
        self.beginResetModel()
        self._residual_solution, self._residual_table = None, {}
        self._set_rows(*self._ordered(project.points))
        self.endResetModel()

    def _set_rows(self, rows: list[Point], keys: list | None = None) -> None:
        """The rows in display order, with their sort keys when sorted (computed when not given)."""
        self._rows = rows
        self._row_of = {p.id: k for k, p in enumerate(rows)}
        if not self.sorted:
            self._keys = []
        else:
            self._keys = keys if keys is not None else [self._sort_value(p, self._sort_column) for p in rows]

    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        project = self.project
        if self.sorted:
            self._on_points_changed_sorted(kind, point_id)
        elif kind == "added" and point_id in project and project.index_of(point_id) == len(self._rows):
            row = len(self._rows)  # appended (a click): O(1)
            self.beginInsertRows(QModelIndex(), row, row)
            self._rows.append(project.point(point_id))
            self._row_of[point_id] = row
            self.endInsertRows()
        elif kind in ("moved", "role", "flags", "object") and point_id in self._row_of \
                and point_id in project and len(project) == len(self._rows):
            row = self._row_of[point_id]  # the same row, a new Point: O(1)
            self._rows[row] = project.point(point_id)
            self.dataChanged.emit(self.index(row, 0), self.index(row, len(COLUMNS) - 1))
        elif kind == "added" and point_id in project:
            row = project.index_of(point_id)
            self.beginInsertRows(QModelIndex(), row, row)
            self._set_rows(project.points)
            self.endInsertRows()
        elif kind == "removed" and point_id in self._row_of:
            row = self._row_of[point_id]
            self.beginRemoveRows(QModelIndex(), row, row)
            self._set_rows(project.points)
            self.endRemoveRows()
        elif kind == "renamed" and point_id in project and len(project) == len(self._rows):
            row = project.index_of(point_id)
            self._set_rows(project.points)
            self.dataChanged.emit(self.index(row, 0), self.index(row, len(COLUMNS) - 1))
        else:  # "reset" or anything unexpected: start over
            self.beginResetModel()
            self._set_rows(project.points)
            self.endResetModel()

    def _on_points_changed_sorted(self, kind: str, point_id: str | None) -> None:
        """The same edits while the rows are sorted: a new row goes to its place, a changed key re-sorts."""
        project = self.project
        if kind == "added" and point_id in project and len(project) == len(self._rows) + 1:
            point = project.point(point_id)
            key = self._sort_value(point, self._sort_column)
            row = self._insertion_row(key)
            self.beginInsertRows(QModelIndex(), row, row)
            self._rows.insert(row, point)
            self._keys.insert(row, key)
            self._row_of = {p.id: k for k, p in enumerate(self._rows)}
            self.endInsertRows()
        elif kind in ("moved", "role", "flags", "object") and point_id in self._row_of \
                and point_id in project and len(project) == len(self._rows):
            row = self._row_of[point_id]
            self._rows[row] = project.point(point_id)
            if self._sort_value(self._rows[row], self._sort_column) != self._keys[row]:
                self._reorder()
            else:
                self.dataChanged.emit(self.index(row, 0), self.index(row, len(COLUMNS) - 1))
        elif kind == "removed" and point_id in self._row_of and len(project) == len(self._rows) - 1:
            row = self._row_of[point_id]
            self.beginRemoveRows(QModelIndex(), row, row)
            del self._rows[row]
            del self._keys[row]
            self._row_of = {p.id: k for k, p in enumerate(self._rows)}
            self.endRemoveRows()
        elif kind == "renamed" and point_id in project and len(project) == len(self._rows):
            self._reorder()
        else:
            self.beginResetModel()
            self._set_rows(*self._ordered(project.points))
            self.endResetModel()

    # ---- sorting -----------------------------------------------------------------------
    @property
    def sorted(self) -> bool:
        """True while the rows are sorted by a column (else they are in project order)."""
        return self._sort_column >= 0

    def sort(self, column: int, order: Qt.SortOrder = Qt.SortOrder.AscendingOrder) -> None:  # Qt override
        """Order the rows by ``column`` (``-1``: project order), keeping the order of equal keys.

        The keys (:meth:`sort_key`: numbers for coordinates and residuals, natural order for ids) are
        computed once per row and sorted in Python, so a header click on 5,000 rows costs one pass,
        not a Python comparison per pair. The order follows edits and new solutions (a changed key
        moves its row; a new point goes to its place).
        """
        self._sort_column = column if 0 <= column < len(COLUMNS) else -1
        self._sort_order = order
        self._reorder()

    def _ordered(self, points: list[Point]) -> tuple[list[Point], list | None]:
        """``points`` (project order) in the current sort order, with their keys (``None`` unsorted)."""
        if not self.sorted:
            return list(points), None
        col = self._sort_column
        keys = [self._sort_value(p, col) for p in points]
        descending = self._sort_order == Qt.SortOrder.DescendingOrder
        try:
            order = sorted(range(len(points)), key=keys.__getitem__, reverse=descending)
        except TypeError:  # keys of mixed types: compare their text
            order = sorted(range(len(points)), key=lambda k: str(keys[k]), reverse=descending)
        return [points[k] for k in order], [keys[k] for k in order]

    def _insertion_row(self, key) -> int:
        """Where a row with ``key`` goes among the sorted rows (after its equals: project order)."""
        lo, hi = 0, len(self._keys)
        descending = self._sort_order == Qt.SortOrder.DescendingOrder
        while lo < hi:
            mid = (lo + hi) // 2
            try:
                before = key < self._keys[mid] if not descending else self._keys[mid] < key
            except TypeError:
                before = str(key) < str(self._keys[mid]) if not descending else str(self._keys[mid]) < str(key)
            if before:
                hi = mid
            else:
                lo = mid + 1
        return lo

    def _reorder(self) -> None:
        """Put the rows in the current order (a layout change: selections and the current cell follow)."""
        self.layoutAboutToBeChanged.emit()
        old_rows = self._rows
        self._set_rows(*self._ordered(self.project.points))
        persistent = self.persistentIndexList()
        moved = []
        for index in persistent:
            row = self._row_of.get(old_rows[index.row()].id) if 0 <= index.row() < len(old_rows) else None
            moved.append(self.index(row, index.column()) if row is not None else QModelIndex())
        self.changePersistentIndexList(persistent, moved)
        self.layoutChanged.emit()

    # ---- residuals and flags (from the workspace) ---------------------------------------
    @property
    def _residuals(self) -> dict[str, tuple[float | None, float | None]]:
        """``{id: (left_px, right_px)}`` of the solution shown (:func:`residuals_from_solution`, once per solve)."""
        if self._residual_table is None:
            self._residual_table = residuals_from_solution(self._residual_solution)
        return self._residual_table

    def _on_solution_changed(self, solution: Any) -> None:
        # read when the table paints or sorts: not in the solution's handlers, before the panes paint it
        self._residual_solution, self._residual_table = solution, None
        if self.sorted and (self._sort_column in _RESIDUAL or self._sort_column == COL["flags"]):
            self._reorder()  # the keys are the new residuals
        elif self._rows:
            self.dataChanged.emit(self.index(0, COL["res_left"]), self.index(len(self._rows) - 1, COL["flags"]))

    @property
    def large_threshold(self) -> float | None:
        """The re-fitted residual (px) above which a point of low leverage is flagged; ``None`` unchecked."""
        return self.workspace.misclick.threshold_px if self.workspace.solved else None

    @property
    def check_note(self) -> str:
        """Why the mis-click check did not run ("" when it ran or nothing is solved)."""
        return self.workspace.misclick_note

    def residual(self, point_id: str, side: str) -> float | None:
        """The shown residual of a point on one side, pixels (``None`` when not solved)."""
        return self._residuals.get(point_id, (None, None))[0 if side == "left" else 1]

    def is_large(self, point_id: str) -> bool:
        return self.workspace.is_suspicious(point_id)

    def refit_residual(self, point_id: str) -> float | None:
        """The residual the mis-click check judged (pixels, ``None`` when unknown).

        ``max(d_left, d_right)`` against the correlation re-fitted without the flagged
        points (for a flagged point: without itself), see :func:`apdesk.core.misclick.flag_large_residuals`.
        """
        return self.workspace.refit_residual(point_id)

    def suspicious_points(self) -> list[tuple[str, float]]:
        """The flagged points as ``(id, re-fitted residual px)``, worst first."""
        return self.workspace.suspicious_points()

    # ---- Qt model interface --------------------------------------------------------
    def rowCount(self, parent: QModelIndex = QModelIndex()) -> int:  # noqa: B008 (Qt signature)
        return 0 if parent.isValid() else len(self._rows)

    def columnCount(self, parent: QModelIndex = QModelIndex()) -> int:  # noqa: B008
        return 0 if parent.isValid() else len(COLUMNS)

    def headerData(self, section: int, orientation: Qt.Orientation, role: int = Qt.ItemDataRole.DisplayRole):
        if orientation != Qt.Orientation.Horizontal or not 0 <= section < len(COLUMNS):
            return None
        if role == Qt.ItemDataRole.DisplayRole:
            return COLUMNS[section][1]
        if role == Qt.ItemDataRole.ToolTipRole:
            return COLUMNS[section][2]
        return None

    def point_id(self, row: int) -> str | None:
        return self._rows[row].id if 0 <= row < len(self._rows) else None

    def row_of(self, point_id: str) -> int | None:
        return self._row_of.get(point_id)

    def flags(self, index: QModelIndex) -> Qt.ItemFlag:
        base = Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable
        if not index.isValid():
            return Qt.ItemFlag.NoItemFlags
        col = index.column()
        if col in (COL["id"], COL["role"]) or col in _COORD:
            return base | Qt.ItemFlag.ItemIsEditable
        if col == COL["flags"]:
            return base | Qt.ItemFlag.ItemIsUserCheckable
        return base

    def _flags_text(self, p: Point) -> str:
        words = []
        if p.check:
            words.append("check")
        if p.extra.get("suggested"):  # accepted from Tools ▸ Suggest (apdesk.matching.suggest.SUGGESTED_KEY)
            words.append("suggested")
        if self.is_large(p.id):
            # The number the flag judged: a mis-click hides in its own fit, so the
            # residual columns (full fit) look like the neighbours'.
            r = format_number(self.refit_residual(p.id), 2)
            limit = format_number(self.large_threshold, 2)
            words.append(f"large residual: {r} px re-fitted (limit {limit})" if r and limit
                         else "large residual")
        return ", ".join(words)

    def data(self, index: QModelIndex, role: int = Qt.ItemDataRole.DisplayRole):
        if not index.isValid() or not 0 <= index.row() < len(self._rows):
            return None
        p = self._rows[index.row()]
        col = index.column()
        if role == ID_ROLE:
            return p.id
        if role in (Qt.ItemDataRole.DisplayRole, Qt.ItemDataRole.EditRole):
            if col == COL["id"]:
                return p.id
            if col == COL["role"]:
                return p.role or ""
            if col in _COORD:
                side, k = _COORD[col]
                xy = p.xy(side)
                if xy is None:
                    return ""
                # Edit with the full value; show two decimals (1/100 px).
                return repr(xy[k]) if role == Qt.ItemDataRole.EditRole else format_number(xy[k], 2)
            if col in _RESIDUAL:
                return format_number(self._residuals.get(p.id, (None, None))[_RESIDUAL[col]], 2)
            if col == COL["flags"]:
                return self._flags_text(p)
            return None
        if role == SORT_ROLE:
            return self._sort_value(p, col)
        if role == Qt.ItemDataRole.CheckStateRole and col == COL["flags"]:
            return Qt.CheckState.Checked if p.check else Qt.CheckState.Unchecked
        if role == Qt.ItemDataRole.BackgroundRole and self.is_large(p.id):
            return QBrush(_LARGE_BG)
        if role == Qt.ItemDataRole.ForegroundRole and self.is_large(p.id):
            return QBrush(_LARGE_FG)
        if role == Qt.ItemDataRole.FontRole and p.check:
            font = QFont()
            font.setItalic(True)  # check points: shown, not used
            return font
        if role == Qt.ItemDataRole.TextAlignmentRole and (col in _COORD or col in _RESIDUAL):
            return int(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        if role == Qt.ItemDataRole.ToolTipRole:
            if self.is_large(p.id) and (col in _RESIDUAL or col == COL["flags"]):
                r = format_number(self.refit_residual(p.id), 2) or "–"
                thr = format_number(self.large_threshold, 2) or "–"
                return (f"Large residual: {r} px from the correlation of the other points "
                        f"(threshold {thr} px for a point of low leverage) — check this point "
                        "for a mis-click.\n"
                        "The residual columns come from the fit that includes this point, "
                        "which pulls its own residual down.")
            if col == COL["flags"]:
                return "Tick to make this a check point (not used in the solve, residual still shown)"
            if col == COL["id"]:
                return p.id  # whole, where the column elides a very long id
        return None

    def _sort_value(self, p: Point, col: int):
        """A sort key: numbers for coordinates/residuals (missing sorts lowest)."""
        if col == COL["id"]:
            return _natural_key(p.id)
        if col == COL["role"]:
            return (0, p.role) if p.role else (1, "")
        if col in _COORD:
            side, k = _COORD[col]
            xy = p.xy(side)
            return -math.inf if xy is None else xy[k]
        if col in _RESIDUAL:
            r = self._residuals.get(p.id, (None, None))[_RESIDUAL[col]]
            return -math.inf if r is None else r
        if col == COL["flags"]:
            r = (self.refit_residual(p.id) if self.refit_residual(p.id) is not None else -math.inf) if self.is_large(p.id) else -math.inf
            return (self.is_large(p.id), r, p.check)
        return 0

    def sort_key(self, row: int, col: int):
        return self._sort_value(self._rows[row], col)

    def setData(self, index: QModelIndex, value: Any, role: int = Qt.ItemDataRole.EditRole) -> bool:
        if not index.isValid() or not 0 <= index.row() < len(self._rows):
            return False
        p = self._rows[index.row()]
        col = index.column()
        if role == Qt.ItemDataRole.CheckStateRole and col == COL["flags"]:
            check = Qt.CheckState(value) == Qt.CheckState.Checked if not isinstance(value, bool) else value
            return self._push(SetCheckCommand, self.project, p.id, bool(check))
        if role != Qt.ItemDataRole.EditRole:
            return False
        text = "" if value is None else str(value).strip()
        if col == COL["id"]:
            if text == p.id:
                return False
            return self._push(RenamePointCommand, self.project, p.id, text)
        if col == COL["role"]:
            role_text = text.upper() or None
            if role_text == p.role:
                return False
            if role_text is not None and role_text not in BASIC_ROLES:
                return self._refuse(f"role must be one of {', '.join(BASIC_ROLES)} or empty, got {text!r}")
            return self._push(SetRoleCommand, self.project, p.id, role_text)
        if col in _COORD:
            return self._set_coordinate(p, col, text)
        return False

    def _set_coordinate(self, p: Point, col: int, text: str) -> bool:
        side, k = _COORD[col]
        old = p.xy(side)
        if text == "":
            if old is None:
                return False
            return self._push(MovePointCommand, self.project, p.id, side, None)
        try:
            v = float(text.replace(",", ".")) if text.count(",") == 1 and "." not in text else float(text)
        except ValueError:
            return self._refuse(f"point {p.id}: {text!r} is not a number")
        if not math.isfinite(v):
            return self._refuse(f"point {p.id}: coordinates must be finite numbers")
        if old is None:
            return self._refuse(f"point {p.id} has no {side} position yet: measure it in the {side} image first")
        new = (v, old[1]) if k == 0 else (old[0], v)
        if new == old:
            return False
        return self._push(MovePointCommand, self.project, p.id, side, new)

    def _push(self, make_command, *args) -> bool:
        error = push_edit(self.undo_stack, make_command, *args)
        if error is not None:
            return self._refuse(error)
        return True

    def _refuse(self, message: str) -> bool:
        self.edit_refused.emit(message)
        return False


class _PointsSortProxy(QSortFilterProxyModel):
    """Passes sorting on to the model (:meth:`PointsTableModel.sort`), which orders its rows itself.

    The proxy's own sort would call a Python comparison (or ``data()``) for every pair of rows: 0.6–2 s
    for one header click at 5,000 points. The proxy stays, in project order of the model's rows, so
    every ``mapFromSource``/``mapToSource`` of its users keeps working.
    """

    def sort(self, column: int, order: Qt.SortOrder = Qt.SortOrder.AscendingOrder) -> None:  # Qt override
        self.sourceModel().sort(column, order)


class PointsTableView(QTableView):
    """The points table widget (model + sort proxy + view).

    Parameters
    ----------
    project : Project
    undo_stack : QUndoStack
    parent : QWidget, optional
    """

    point_selected = Signal(str)
    message = Signal(str)

    def __init__(self, workspace: Workspace, undo_stack: QUndoStack, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.points_model = PointsTableModel(workspace, undo_stack, self)
        self.proxy = _PointsSortProxy(self)
        self.proxy.setSourceModel(self.points_model)
        self.proxy.setDynamicSortFilter(True)
        self.setModel(self.proxy)
        self.setSortingEnabled(True)
        self.sortByColumn(-1, Qt.SortOrder.AscendingOrder)  # project order until a header is clicked
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.setEditTriggers(QAbstractItemView.EditTrigger.DoubleClicked
                             | QAbstractItemView.EditTrigger.EditKeyPressed
                             | QAbstractItemView.EditTrigger.AnyKeyPressed)
        self.setAlternatingRowColors(True)
        self.verticalHeader().setVisible(False)
        self.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 6)
        header = self.horizontalHeader()
        # Numbers get the width of a wide number and their header, the notes column room for
        # one flag text, the rest of a wide dock stays empty. Fixed from the font once: sizing
        # to the contents would read every row of a 20,000-point table on every edit.
        header.setSectionResizeMode(QHeaderView.ResizeMode.Interactive)
        header.setStretchLastSection(False)
        header.setDefaultAlignment(Qt.AlignmentFlag.AlignCenter)
        for col, width in enumerate(self._column_widths()):
            self.setColumnWidth(col, width)
        self.setWordWrap(False)
        # The check box must read on the dark palette: an outlined box, filled in the
        # check-point colour of the markers when ticked.
        self.setStyleSheet(
            "QTableView::indicator { width: 11px; height: 11px; border: 1px solid #9aa0a6;"
            " border-radius: 2px; background: transparent; }"
            f"QTableView::indicator:checked {{ background: {_CHECK_COLOUR}; border-color: {_CHECK_COLOUR}; }}"
            "QTableView::indicator:hover { border-color: #ffffff; }")
        self.selectionModel().selectionChanged.connect(self._on_selection_changed)
        self.points_model.edit_refused.connect(self.message)
        self.points_model.modelReset.connect(self._restore_selection)
        self._selected_id: str | None = None
        source = self.source_model
        source.modelReset.connect(lambda: self._fit_id_column(0, source.rowCount() - 1))
        source.rowsInserted.connect(lambda _parent, first, last: self._fit_id_column(first, last))
        source.dataChanged.connect(lambda top, bottom, *_: self._fit_id_column(top.row(), bottom.row())
                                   if top.column() <= COL["id"] <= bottom.column() else None)
        self._fit_id_column(0, source.rowCount() - 1)

    def _fit_id_column(self, first: int, last: int) -> None:
        """Widen the ID column to the longest id of rows ``first..last`` (never narrower; at most
        :data:`MAX_ID_COLUMN_PX`): only the changed rows are measured, so an edit costs O(1)."""
        source, col = self.source_model, COL["id"]
        metrics = self.fontMetrics()
        widest = max((metrics.horizontalAdvance(str(source.data(source.index(row, col))))
                      for row in range(max(first, 0), min(last, source.rowCount() - 1) + 1)), default=0)
        width = min(widest + 16, MAX_ID_COLUMN_PX)
        if width > self.columnWidth(col):
            self.setColumnWidth(col, width)

    def _column_widths(self) -> list[int]:
        """Column widths (px) from the font: the header or a wide value, whichever is wider."""
        samples = {"id": "M000000", "role": "G0", "res_left": "0000.00", "res_right": "0000.00",
                   "flags": "  check, large residual: 00.00 px re-fitted (limit 0.00)  "}
        bold = QFont(self.font())
        bold.setBold(True)
        header = QFontMetricsF(bold)
        body = self.fontMetrics()
        return [int(max(header.horizontalAdvance(title), body.horizontalAdvance(samples.get(key, "-00000.00")))) + 16
                for key, title, _ in COLUMNS]

    @property
    def source_model(self) -> PointsTableModel:
        """The table model over the project (``is_large(id)``, ``residual(id, side)``)."""
        return self.points_model

    def detach(self) -> None:
        """Stop listening to the project (before the view is thrown away)."""
        self.points_model.detach()

    # ---- selection sync ------------------------------------------------------------
    def selected_ids(self) -> list[str]:
        """Ids of the selected rows, in view order."""
        rows = sorted({ix.row() for ix in self.selectionModel().selectedRows()})
        return [self.proxy.index(r, 0).data(ID_ROLE) for r in rows]

    def current_id(self) -> str | None:
        return self._selected_id

    def _on_selection_changed(self, *_: Any) -> None:
        ids = self.selected_ids()
        current = self.currentIndex()
        pid = current.data(ID_ROLE) if current.isValid() and current.data(ID_ROLE) in ids else None
        pid = pid or (ids[0] if ids else None)
        if pid is not None and pid != self._selected_id:
            self._selected_id = pid
            self.point_selected.emit(pid)
        elif pid is None:
            self._selected_id = None

    def select_point(self, point_id: str | None) -> None:
        """Select (and scroll to) a point's row; does not emit :attr:`point_selected`."""
        self.blockSignals(True)  # our own point_selected: no echo back to the panes
        try:
            row = self.points_model.row_of(point_id) if point_id is not None else None
            if row is None:
                self.selectionModel().clearSelection()
                self._selected_id = None
                return
            proxy_index = self.proxy.mapFromSource(self.points_model.index(row, 0))
            flags = (QItemSelectionModel.SelectionFlag.ClearAndSelect
                     | QItemSelectionModel.SelectionFlag.Rows)
            self.selectionModel().setCurrentIndex(proxy_index, flags)
            self._selected_id = point_id
            self.scrollTo(proxy_index, QAbstractItemView.ScrollHint.EnsureVisible)
        finally:
            self.blockSignals(False)

    def _restore_selection(self) -> None:
        if self._selected_id is not None:
            self.select_point(self._selected_id)

    # ---- keys ------------------------------------------------------------------------
    def delete_selected(self) -> None:
        """Delete the selected points in one undo step."""
        ids = self.selected_ids()
        if ids:
            error = push_edit(self.points_model.undo_stack, RemovePointsCommand, self.points_model.project, ids)
            if error:
                self.message.emit(error)

    def keyPressEvent(self, event) -> None:  # Qt override
        if event.matches(QKeySequence.StandardKey.Delete) or event.key() == Qt.Key.Key_Backspace:
            if self.state() != QAbstractItemView.State.EditingState:
                self.delete_selected()
                event.accept()
                return
        super().keyPressEvent(event)
