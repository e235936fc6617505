"""Correlation fine-tune in the GUI: the settings box and the hook the window calls.

After the operator clicks the second image of a pair, the main window calls
:func:`refine_partner` ``(window, anchor_side, anchor_xy, side, click_xy)`` and uses
``result.xy`` as the partner position: the refined one when accepted, the click
itself when refused (the message goes to the status bar either way).

Settings:
*fine-tune every new click* (the panel's box, Edit ▸ Fine-tune every new click) is the operator's way of
measuring, not a property of the project: the window remembers it (:func:`apdesk.qt.settings.fine_tune_every_click`),
switching it is no undo step and leaves the project unmodified. A ``refine_by_correlation`` key that older
versions wrote into a project is kept in the file and not read.
``project.settings["refine_parameters"]`` — ``{"patch", "search", "threshold"}``, saved with the project: with the
main window's undo stack each change is one undo step
(:class:`~apdesk.commands.document.SetSettingCommand`; consecutive changes of the same
spin box merge into one), and the panel follows undo/redo through the project's
``settings_changed`` event.

The status bar's line of the last fine-tune (:class:`RefineOutcomeLabel`) is transient: it goes at the next edit
after its own, or after :data:`OUTCOME_SHOWN_MS`, so it never seems to speak of a point measured later.

Signals
-------
RefinePanel.settings_changed(dict)
    The operator changed a setting (already written to the project).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from PySide6.QtCore import QTimer, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack
from PySide6.QtWidgets import QCheckBox, QDoubleSpinBox, QFormLayout, QLabel, QSpinBox, QWidget

from apdesk.commands.document import SetSettingCommand
from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.matching.ncc import RefineResult, refine_by_correlation
from apdesk.project.model import Project

__all__ = ["RefineSettings", "RefinePanel", "RefineOutcomeLabel", "refine_partner", "refine_against_anchor",
           "ENABLED_KEY", "PARAMETERS_KEY", "OUTCOME_SHOWN_MS"]

#: The project setting older versions stored the fine-tune switch in (kept in the file, no longer read).
ENABLED_KEY = "refine_by_correlation"
PARAMETERS_KEY = "refine_parameters"
#: How long (ms) the status bar shows the last fine-tune's coefficient when no later edit clears it sooner.
OUTCOME_SHOWN_MS = 10000


@dataclass(frozen=True)
class RefineSettings:
    """Fine-tune options: patch side and search radius in pixels, minimum coefficient."""

    enabled: bool = False
    patch: int = 21
    search: int = 15
    threshold: float = 0.7

    @classmethod
    def of_project(cls, project: Project, enabled: bool = False) -> "RefineSettings":
        """The project's parameters (missing or bad fields fall back to the defaults), with ``enabled`` given."""
        d = cls()
        enabled = bool(enabled)
        value = project.settings.get(PARAMETERS_KEY)
        if not isinstance(value, Mapping):
            return cls(enabled=enabled)
        try:
            patch = int(value.get("patch", d.patch))
            search = int(value.get("search", d.search))
            threshold = float(value.get("threshold", d.threshold))
        except (TypeError, ValueError):
            return cls(enabled=enabled)
        if not np.isfinite(threshold):
            threshold = d.threshold
        return cls(enabled=enabled, patch=min(max(patch, 7), 101), search=min(max(search, 2), 200),
                   threshold=float(np.clip(threshold, 0.0, 1.0)))

    def parameters(self) -> dict[str, Any]:
        return {"patch": self.patch, "search": self.search, "threshold": self.threshold}


def refine_against_anchor(images: Mapping[str, Any], anchor_side: str, anchor_xy, side: str, click_xy,
                          F: Any = None, settings: RefineSettings | None = None,
                          solution: Any = None) -> RefineResult:
    """Fine-tune a click in image ``side`` against the patch about ``anchor_xy`` in the other image.

    Parameters
    ----------
    images : mapping
        ``{"left": ndarray, "right": ndarray}`` (full resolution; grey or RGB).
    anchor_side : {"left", "right"}
        The image of the first click (the template), the opposite of ``side``.
    anchor_xy, click_xy : (x, y)
        The first click and the second click, pixels.
    side : {"left", "right"}
        The image just clicked.
    F : ndarray (3, 3), optional
        The solved pixel correlation ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``; when given the
        search runs along the anchor's epipolar line.
    settings : RefineSettings, optional
    solution : StereoSolution, optional
        The solved pair: its ``F`` and the 95 % band of the anchor's epipolar line
        (``band_half_width_px``) — the search then runs inside the band
        (:func:`apdesk.matching.ncc.refine_by_correlation`, ``band_half_width``).

    Returns
    -------
    RefineResult
        Tests false (with the click as ``xy``) when refused; never raises for bad input.
    """
    settings = settings or RefineSettings()
    try:
        guess = (float(click_xy[0]), float(click_xy[1]))
        anchor = (float(anchor_xy[0]), float(anchor_xy[1]))
    except (TypeError, ValueError, IndexError):
        return RefineResult(False, (0.0, 0.0), None, "fine-tune needs a click in both images")
    if anchor_side == side or side not in ("left", "right"):
        return RefineResult(False, guess, None, "fine-tune needs one click in each image")
    line = band = None
    if solution is not None and getattr(solution, "F", None) is not None:
        F = solution.F
        probe = solution.band_half_width_px(anchor, anchor_side, [guess])
        if probe is not None and np.all(np.isfinite(probe)):
            def band(at, _solution=solution, _anchor=anchor, _side=anchor_side):
                return _solution.band_half_width_px(_anchor, _side, at)
    if F is not None:
        F_arr = np.asarray(F, dtype=float)
        if F_arr.shape == (3, 3) and np.all(np.isfinite(F_arr)):
            candidate = epipolar_line_pixels(F_arr, np.asarray(anchor, float), anchor_side)
            if np.any(candidate):
                line = candidate
    return refine_by_correlation(images.get(anchor_side), anchor, images.get(side), guess, epipolar_line=line,
                                 patch=settings.patch, search=settings.search, threshold=settings.threshold,
                                 band_half_width=band if line is not None else None)


def _pane_image(window: Any, side: str) -> np.ndarray | None:
    pane = getattr(window, "panes", {}).get(side)
    pyramid = getattr(pane, "pyramid", None)
    return getattr(pyramid, "base", None)


def refine_partner(window: Any, anchor_side: str, anchor_xy, side: str, click_xy) -> RefineResult:
    """The main window's hook: refine the second click of a pair, report in the status bar.

    Reads the images from ``window.panes[side].pyramid.base``, the solved F from
    ``window.fundamental`` (the band of the epipolar line from ``window.solution`` when it has
    one) and the settings from ``window.project``. The returned
    ``xy`` is the refined position when accepted, else the click.
    """
    project = getattr(window, "project", None)
    settings = RefineSettings.of_project(project) if project is not None else RefineSettings()
    images = {s: _pane_image(window, s) for s in ("left", "right")}
    F = getattr(window, "fundamental", None)
    solution = getattr(window, "solution", None)
    result = refine_against_anchor(images, anchor_side, anchor_xy, side, click_xy,
                                   F=F if not callable(F) else F(), settings=settings,
                                   solution=solution if solution and hasattr(solution, "band_half_width_px") else None)
    show = getattr(window, "show_message", None)
    if callable(show):
        show(("Fine-tuned: " if result.ok else "Fine-tune refused: ") + result.message)
    panel = getattr(window, "refine_panel", None)
    if isinstance(panel, RefinePanel):
        panel.show_result(result)
    return result


#: Undo-history labels of the fine-tune parameters.
_PARAMETER_LABELS = {"patch": "Fine-tune patch", "search": "Fine-tune search radius",
                     "threshold": "Fine-tune min. coefficient"}
#: QUndoCommand ids: consecutive changes of one parameter merge into one step.
_PARAMETER_IDS = {"patch": 0x5EF1, "search": 0x5EF2, "threshold": 0x5EF3}


class _SetRefineParameterCommand(SetSettingCommand):
    """Set ``refine_parameters`` after one spin box changed; repeats of that box merge.

    Parameters
    ----------
    project : Project
    value : dict
        The new ``{"patch", "search", "threshold"}``.
    field : {"patch", "search", "threshold"}
        The parameter that changed (the label and the merge id).
    """

    def __init__(self, project: Project, value: dict[str, Any], field: str) -> None:
        self.field = field
        super().__init__(project, PARAMETERS_KEY, value, f"{_PARAMETER_LABELS[field]}: {value[field]}")

    def id(self) -> int:  # noqa: A003 (Qt override)
        return _PARAMETER_IDS[self.field]

    def mergeWith(self, other: QUndoCommand) -> bool:  # noqa: N802 (Qt override)
        if not isinstance(other, _SetRefineParameterCommand) or other.field != self.field:
            return False
        self.new = other.new
        self.setText(other.text())
        self.setObsolete(self.new == self.old)  # back where it started: no step at all
        return True


class RefineOutcomeLabel(QLabel):
    """The status bar's line of the last fine-tune: coefficient and move (green), or the refusal (amber).

    Transient: cleared after :data:`OUTCOME_SHOWN_MS`, or by the next change of ``undo_stack``'s index after the
    edit the fine-tune belongs to (pushed in the same event as :meth:`show_outcome`), whichever comes first; the
    Fine-tune dock's *Last* line keeps it.
    """

    def __init__(self, undo_stack: QUndoStack, parent: QWidget | None = None) -> None:
        super().__init__("", parent)
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self.clear)
        self._armed = False  # True once the fine-tune's own edit is on the stack: the next one clears
        undo_stack.indexChanged.connect(self._on_edit)

    def show_outcome(self, result: Any, click_xy: tuple[float, float], xy: tuple[float, float]) -> None:
        """Show ``result`` (a :class:`RefineResult`) of a fine-tune that moved ``click_xy`` to ``xy``."""
        score = getattr(result, "score", None)
        r = f"r = {score:.2f}" if isinstance(score, float) and math.isfinite(score) else "no correlation"
        if bool(result):
            moved = math.hypot(xy[0] - click_xy[0], xy[1] - click_xy[1])
            self.setText(f"fine-tune {r}, moved {moved:.1f} px")
            self.setStyleSheet("color: #8ce99a;")
        else:
            self.setText(f"fine-tune refused ({r}): click kept")
            self.setStyleSheet("color: #ffc078; font-weight: 600;")
        self.setToolTip(str(getattr(result, "message", "")) + " (the Fine-tune dock keeps the last result)")
        self._armed = False
        QTimer.singleShot(0, self._arm)  # after the edit this fine-tune belongs to, pushed in this event
        self._timer.start(OUTCOME_SHOWN_MS)

    def clear(self) -> None:  # Qt override (QLabel.clear)
        self._timer.stop()
        self._armed = False
        self.setToolTip("")
        super().clear()

    def _arm(self) -> None:
        self._armed = bool(self.text())

    def _on_edit(self, _index: int) -> None:
        if self._armed:
            self.clear()


class RefinePanel(QWidget):
    """The fine-tune options and the last coefficient.

    Parameters
    ----------
    project : Project
        Holds the parameters (patch, search radius, minimum coefficient).
    undo_stack : QUndoStack, optional
        Where each change of a parameter becomes one undo step; without it the project is set directly.
    every_click : bool
        The box *Fine-tune clicks by correlation* (the window's setting, not the project's).
    parent : QWidget, optional
    """

    settings_changed = Signal(dict)

    def __init__(self, project: Project, undo_stack: QUndoStack | None = None, every_click: bool = False,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.project = project
        self.undo_stack = undo_stack
        self._loading = False
        self.enabled_box = QCheckBox("Fine-tune clicks by correlation")
        self.enabled_box.setToolTip("After a click in the second image, move it to the best match of the "
                                    "first image's patch (along the epipolar line once solved)")
        self.patch_box = QSpinBox()
        self.patch_box.setRange(7, 101)
        self.patch_box.setSingleStep(2)
        self.patch_box.setSuffix(" px")
        self.search_box = QSpinBox()
        self.search_box.setRange(2, 200)
        self.search_box.setSuffix(" px")
        self.threshold_box = QDoubleSpinBox()
        self.threshold_box.setRange(0.0, 1.0)
        self.threshold_box.setSingleStep(0.05)
        self.threshold_box.setDecimals(2)
        self.result_label = QLabel("–")
        self.result_label.setWordWrap(True)
        form = QFormLayout(self)
        form.addRow(self.enabled_box)
        form.addRow("Patch", self.patch_box)
        form.addRow("Search radius", self.search_box)
        form.addRow("Min. coefficient", self.threshold_box)
        form.addRow("Last", self.result_label)
        self.enabled_box.setChecked(bool(every_click))
        self._load()
        for box in (self.patch_box, self.search_box, self.threshold_box):
            box.valueChanged.connect(self._store_parameters)
        self.enabled_box.toggled.connect(self._store_enabled)
        project.events.settings_changed.connect(self._on_setting)

    def settings(self) -> RefineSettings:
        return RefineSettings(self.enabled_box.isChecked(), self.patch_box.value() | 1,
                              self.search_box.value(), float(self.threshold_box.value()))

    def show_result(self, result: RefineResult) -> None:
        """Show the outcome of the last fine-tune (coefficient or why refused)."""
        prefix = "accepted: " if result.ok else "refused: "
        self.result_label.setText(prefix + result.message)

    def _load(self) -> None:
        # Not blockSignals: whoever follows the box (the window's Fine-tune action) hears
        # an undo/redo; the panel's own handlers skip what they are told while loading.
        s = RefineSettings.of_project(self.project)
        self._loading = True
        try:
            self.patch_box.setValue(s.patch)
            self.search_box.setValue(s.search)
            self.threshold_box.setValue(s.threshold)
        finally:
            self._loading = False

    def _store_enabled(self, _enabled: bool) -> None:
        self._emit_settings()  # the window keeps it (no undo step, the project unchanged)

    def _store_parameters(self, *_: Any) -> None:
        if self._loading:
            return
        # Each write echoes to _on_setting; reloading the same values is a no-op.
        new = self.settings().parameters()
        old = RefineSettings.of_project(self.project).parameters()
        changed = [field for field in new if new[field] != old[field]]
        if not changed:
            self._load()  # e.g. an even patch typed: the box shows the odd size in use
        elif self.undo_stack is not None:
            self.undo_stack.push(_SetRefineParameterCommand(self.project, new, changed[0]))
        else:
            self.project.set_setting(PARAMETERS_KEY, new)
        self._emit_settings()

    def _emit_settings(self) -> None:
        s = self.settings()
        self.settings_changed.emit({"enabled": s.enabled, **s.parameters()})

    def _on_setting(self, key: str) -> None:
        if key == PARAMETERS_KEY:
            self._load()
