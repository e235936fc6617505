"""Correlation fine-tune in the GUI: the settings box and the one call the panes make.

After the operator clicks a point in the second image, the window calls
:func:`refine_partner`; when it returns an accepted :class:`RefineResult` the pane
pushes a ``MovePointCommand`` with ``result.xy`` (the click itself stays the guess),
and :meth:`RefinePanel.show_result` shows the correlation coefficient.

The settings live in ``project.settings["refine_by_correlation"]`` as a dict
``{"enabled", "patch", "search", "threshold"}`` (saved with the project).

Signals
-------
RefinePanel.settings_changed(dict)
    The operator changed a setting (already written to the project).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QCheckBox, QDoubleSpinBox, QFormLayout, QLabel, QSpinBox, QWidget

from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.matching.ncc import RefineResult, refine_by_correlation
from apdesk.project.model import Project

__all__ = ["RefineSettings", "RefinePanel", "refine_partner", "SETTINGS_KEY"]

SETTINGS_KEY = "refine_by_correlation"


@dataclass(frozen=True)
class RefineSettings:
    """Fine-tune options: patch side and search radius in pixels, minimum coefficient."""

    enabled: bool = False
    patch: int = 21
    search: int = 15
    threshold: float = 0.7

    @classmethod
    def from_value(cls, value: Any) -> "RefineSettings":
        """From the project setting (a dict, a bare bool, or missing); bad fields fall back."""
        if isinstance(value, bool):
            return cls(enabled=value)
        if not isinstance(value, Mapping):
            return cls()
        d = cls()
        try:
            patch = int(value.get("patch", d.patch))
            search = int(value.get("search", d.search))
            threshold = float(value.get("threshold", d.threshold))
        except (TypeError, ValueError):
            return cls(enabled=bool(value.get("enabled", False)))
        return cls(enabled=bool(value.get("enabled", False)),
                   patch=min(max(patch, 7), 101), search=min(max(search, 2), 200),
                   threshold=float(np.clip(threshold, 0.0, 1.0)) if np.isfinite(threshold) else d.threshold)

    @classmethod
    def of_project(cls, project: Project) -> "RefineSettings":
        return cls.from_value(project.settings.get(SETTINGS_KEY))


def refine_partner(project: Project, point_id: str, side: str, click_xy, images: Mapping[str, Any],
                   F: Any = None, settings: RefineSettings | None = None) -> RefineResult:
    """Fine-tune a click in image ``side`` against the patch of the same point in the other image.

    Parameters
    ----------
    project : Project
    point_id : str
        The point being measured; it must already have a position in the other image.
    side : {"left", "right"}
        The image just clicked (the second of the pair).
    click_xy : (x, y)
        The click, pixels.
    images : mapping
        ``{"left": ndarray, "right": ndarray}`` (a pane's full-resolution arrays).
    F : ndarray (3, 3), optional
        The solved pixel correlation ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``; when given the
        search runs along the point's epipolar line.
    settings : RefineSettings, optional
        Default: the project's.

    Returns
    -------
    RefineResult
        Tests false (with the click as ``xy``) when refused; never raises for bad input.
    """
    settings = settings or RefineSettings.of_project(project)
    other = "left" if side == "right" else "right"
    guess = (float(click_xy[0]), float(click_xy[1]))
    if point_id not in project:
        return RefineResult(False, guess, None, f"no point {point_id!r} to refine")
    anchor = project.point(point_id).xy(other)
    if anchor is None:
        return RefineResult(False, guess, None, f"point {point_id} is not measured in the {other} image yet")
    line = None
    if F is not None:
        F_arr = np.asarray(F, dtype=float)
        if F_arr.shape == (3, 3) and np.all(np.isfinite(F_arr)):
            candidate = epipolar_line_pixels(F_arr, np.asarray(anchor, float), other)
            if np.any(candidate):
                line = candidate
    return refine_by_correlation(images.get(other), anchor, images.get(side), guess, epipolar_line=line,
                                 patch=settings.patch, search=settings.search, threshold=settings.threshold)


class RefinePanel(QWidget):
    """The fine-tune options (stored in the project) and the last coefficient."""

    settings_changed = Signal(dict)

    def __init__(self, project: Project, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.project = project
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
        self._load()
        for box in (self.patch_box, self.search_box, self.threshold_box):
            box.valueChanged.connect(self._store)
        self.enabled_box.toggled.connect(self._store)
        project.events.settings_changed.connect(self._on_setting)

    def settings(self) -> RefineSettings:
        return RefineSettings(self.enabled_box.isChecked(), self.patch_box.value() | 1,
                              self.search_box.value(), float(self.threshold_box.value()))

    def show_result(self, result: RefineResult) -> None:
        """Show the outcome of the last fine-tune (coefficient or why refused)."""
        prefix = "accepted: " if result.ok else "refused: "
        self.result_label.setText(prefix + result.message)

    def _load(self) -> None:
        s = RefineSettings.of_project(self.project)
        for box in (self.enabled_box, self.patch_box, self.search_box, self.threshold_box):
            box.blockSignals(True)
        self.enabled_box.setChecked(s.enabled)
        self.patch_box.setValue(s.patch)
        self.search_box.setValue(s.search)
        self.threshold_box.setValue(s.threshold)
        for box in (self.enabled_box, self.patch_box, self.search_box, self.threshold_box):
            box.blockSignals(False)

    def _store(self, *_: Any) -> None:
        value = asdict(self.settings())
        self.project.set_setting(SETTINGS_KEY, value)  # echoes to _on_setting: reload is a no-op
        self.settings_changed.emit(value)

    def _on_setting(self, key: str) -> None:
        if key == SETTINGS_KEY:
            self._load()
