"""What the two panes draw over the photographs, kept in step with the workspace narrowly.

:class:`PaneOverlays` turns the workspace (points, solution, mis-click flags, half-made pair,
selection) into markers and epipolar lines of the two :class:`~apdesk.qt.image_pane.ImagePane`:

* a point edit (``points_changed`` with an id) updates that point's marker in both panes
  (:meth:`MarkerLayer.update_markers`, which redraws only its neighbourhood);
* a new solution updates the markers whose flag changed, the epipoles and the lines;
* a selection or half-made pair change updates the two markers and the lines involved.

Only an import (``"reset"``), another project or "show all epipolar lines" rebuild everything.

Around the selected point's, the half-made pair's and the hovered point's epipolar line each pane draws
the line's 95 % band (:meth:`apdesk.core.stereo.StereoSolution.epipolar_band`: first-order propagation of
the covariance of F plus σ₀ of the measured point, Student's t at σ₀'s degrees of freedom); it narrows as
points are added and is absent while the solution has no redundancy (exactly 8 points) to estimate σ₀.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.project.model import SIDES, Point
from apdesk.project.workspace import PendingPair, Workspace, other_side
from apdesk.qt.overlays import EpipolarBandItem, Marker, predict_partner

#: Marker keys of the markers that are not points (see :meth:`MarkerLayer.key_of`).
PENDING_KEY, PREDICTED_KEY, EPIPOLE_KEY = "\0pending", "\0predicted", "\0epipole"
#: Two cursor positions this close (px) are the same image point (a pan moves the view by float steps).
SAME_POINT_PX = 1e-6


def finite_xy(value: Any) -> tuple[float, float] | None:
    """``(x, y)`` as floats when both are finite numbers, else ``None``."""
    if value is None:
        return None
    try:
        x, y = float(value[0]), float(value[1])
    except (TypeError, ValueError, IndexError):
        return None
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None


class PaneOverlays:
    """Markers and epipolar lines of both panes, from one workspace.

    Parameters
    ----------
    workspace : Workspace
    panes : dict side -> ImagePane
    """

    def __init__(self, workspace: Workspace, panes: dict) -> None:
        self.workspace = workspace
        self.panes = panes
        self.show_all_lines = False
        self._flagged: frozenset[str] = frozenset()
        self._project = None
        #: Per pane: the bands of the selected point's, the half-made pair's and the hovered point's lines.
        self.selected_bands: dict[str, EpipolarBandItem] = {}
        self.pending_bands: dict[str, EpipolarBandItem] = {}
        self.hover_bands: dict[str, EpipolarBandItem] = {}
        self._hover: tuple[str, tuple[float, float]] | None = None
        for side, pane in panes.items():
            self.selected_bands[side] = EpipolarBandItem("band_selected", z=9.0)
            self.pending_bands[side] = EpipolarBandItem("band_pending", z=9.2)
            self.hover_bands[side] = EpipolarBandItem("band_hover", z=9.5)
            for band in (self.selected_bands[side], self.pending_bands[side], self.hover_bands[side]):
                pane.add_band(band)
        events = workspace.events
        events.project_changed.connect(self._on_project_changed)
        events.solution_changed.connect(self._on_solution_changed)
        events.pending_changed.connect(self._on_pending_changed)
        events.selection_changed.connect(self._on_selection_changed)
        self._on_project_changed(workspace.project)

    # ---- geometry ---------------------------------------------------------------------
    @property
    def fundamental(self) -> np.ndarray | None:
        """The solved F (pixels, ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``) or ``None``."""
        solution = self.workspace.solution
        F = getattr(solution, "F", None) if solution else None
        if F is None:
            return None
        F = np.asarray(F, dtype=float)
        return F if F.shape == (3, 3) and np.all(np.isfinite(F)) else None

    def epipolar_line(self, side: str, xy: tuple[float, float]) -> tuple[float, float, float] | None:
        """The epipolar line in the *other* image of the point ``xy`` measured on ``side``."""
        F = self.fundamental
        if F is None:
            return None
        a, b, c = (float(v) for v in epipolar_line_pixels(F, xy, side))
        return None if a == 0.0 and b == 0.0 else (a, b, c)

    def epipolar_band(self, side: str, xy: tuple[float, float]) -> dict | None:
        """The 95 % band (``{"centre", "lower", "upper", "sigma"}``, pixels) of ``xy``'s line in the other image.

        ``None`` when unsolved, without redundancy (no σ₀) or when the line misses the other image.
        """
        solution = self.workspace.solution
        band_of = getattr(solution, "epipolar_band", None) if solution else None
        if band_of is None or finite_xy(xy) is None:
            return None
        x0, y0, x1, y1 = self.panes[other_side(side)].image_rect()
        band = band_of(xy, side, (x0, x1), (y0, y1))
        return band if band is not None and np.all(np.isfinite(band["sigma"])) else None

    def band_width_px(self, side: str, xy: tuple[float, float], at: tuple[float, float]) -> float | None:
        """Full width (px, 95 %) of the band of ``xy``'s epipolar line at ``at`` in the other image.

        ``2 · StereoSolution.band_half_width_px``; ``None`` without a band (unsolved, no redundancy).
        """
        solution = self.workspace.solution
        half_of = getattr(solution, "band_half_width_px", None) if solution else None
        if half_of is None or finite_xy(xy) is None or finite_xy(at) is None:
            return None
        half = half_of(xy, side, [list(at)])
        if half is None:
            return None
        width = 2.0 * float(np.asarray(half, dtype=float).ravel()[0])
        return width if math.isfinite(width) else None

    def measuring_line_source(self, pane_side: str) -> tuple[str, tuple[float, float]] | None:
        """``(side, xy)`` of the point whose line (and band) is drawn in ``pane_side``: the half-made pair's, else the selected point's."""
        other = other_side(pane_side)
        pending = self.workspace.pending
        if pending is not None:
            return (other, pending.xy) if pending.side == other else None
        selected = self.workspace.selected_point()
        if selected is not None and selected.xy(other) is not None:
            return other, selected.xy(other)
        return None

    def set_hover(self, side: str | None, xy: tuple[float, float] | None = None, force: bool = False) -> None:
        """The cursor is at ``xy`` of pane ``side`` (``None``: left the panes): the band in the other pane follows.

        A cursor on the same image point (a pan drags the photograph along with it) changes nothing, unless
        ``force`` (a new solution).
        """
        hover = (side, xy) if side is not None and finite_xy(xy) is not None else None
        if not force and hover is not None and self._hover is not None and hover[0] == self._hover[0] \
                and math.dist(hover[1], self._hover[1]) < SAME_POINT_PX:
            return
        self._hover = hover
        for pane_side in self.hover_bands:
            band = None
            if self._hover is not None and pane_side == other_side(self._hover[0]):
                band = self.epipolar_band(*self._hover)
            self.hover_bands[pane_side].set_band(band)

    def band_status(self, side: str, cursor: tuple[float, float], hovered: tuple[float, float] | None = None) -> str:
        """What the status bar says about the band at the cursor (``""`` when there is none).

        In a pane that shows the half-made pair's (or the selected point's) line: that band's width at the
        cursor. Otherwise the hovered point's band in the other image, at the place of the cursor's own
        coordinates projected onto the line (where a similar pair puts the partner).
        """
        source = self.measuring_line_source(side)
        if source is not None:
            width = self.band_width_px(source[0], source[1], cursor)
            return "" if width is None else f"band {width:.2f} px (95 %) at the cursor"
        xy = hovered if hovered is not None else cursor
        line = self.epipolar_line(side, xy)
        if line is None:
            return ""
        a, b, c = line
        n2 = a * a + b * b
        d = (a * cursor[0] + b * cursor[1] + c) / n2
        foot = (cursor[0] - d * a, cursor[1] - d * b)
        width = self.band_width_px(side, xy, foot)
        return "" if width is None else f"band {width:.2f} px (95 %) in the {other_side(side)} image"

    def epipole(self, side: str) -> tuple[float, float] | None:
        """The epipole of ``side`` in pixels; ``None`` at infinity (nothing drawn) or unsolved."""
        solution = self.workspace.solution
        return finite_xy(getattr(solution, f"epipole_{side}_pixel", None)) if solution else None

    def predicted_partner(self) -> tuple[float, float] | None:
        """Where the partner of the half-made pair is expected in the other image."""
        pending = self.workspace.pending
        if pending is None:
            return None
        side, other = pending.side, pending.other
        pairs = [(p.xy(side), p.xy(other)) for p in self.workspace.project if p.is_paired]
        if len(pairs) < 3:
            return None
        src = np.array([a for a, _ in pairs])
        dst = np.array([b for _, b in pairs])
        return predict_partner(pending.xy, src, dst, self.epipolar_line(side, pending.xy))

    # ---- markers ------------------------------------------------------------------------
    def point_marker(self, p: Point, side: str) -> Marker | None:
        xy = p.xy(side)
        if xy is None:
            return None
        kind = "basic" if p.role else ("check" if p.check else "tie")
        label = p.id if not p.role or p.role == p.id else f"{p.role} · {p.id}"
        return Marker(xy[0], xy[1], kind, label, p.id, p.id == self.workspace.selected_id,
                      p.id in self._flagged)

    def _pending_markers(self, side: str) -> dict[str, Marker | None]:
        pending = self.workspace.pending
        changes: dict[str, Marker | None] = {PENDING_KEY: None, PREDICTED_KEY: None}
        if pending is not None and pending.side == side:
            changes[PENDING_KEY] = Marker(*pending.xy, "pending", f"{pending.name} ?")
        elif pending is not None:
            predicted = self.predicted_partner()
            if predicted is not None:
                changes[PREDICTED_KEY] = Marker(*predicted, "predicted", f"{pending.name} predicted")
        return changes

    def _epipole_marker(self, side: str) -> dict[str, Marker | None]:
        epipole = self.epipole(side)
        return {EPIPOLE_KEY: Marker(*epipole, "epipole", "epipole") if epipole is not None else None}

    def rebuild(self) -> None:
        """Every marker and line from scratch (another project, an import)."""
        self._flagged = frozenset(self.workspace.misclick.suspicious_ids) if self.workspace.solved else frozenset()
        for side in SIDES:
            markers = [m for m in (self.point_marker(p, side) for p in self.workspace.project) if m is not None]
            extra = {**self._pending_markers(side), **self._epipole_marker(side)}
            markers += [m for m in extra.values() if m is not None]
            self.panes[side].set_markers(markers)
        self.update_lines()

    def image_changed(self, side: str) -> None:
        """A photograph was loaded into ``side``'s pane: the lines are clipped to its frame anew.

        The markers stay (pixel positions do not depend on the image); the pane's new view draws them anew
        at its next paint anyway, so nothing of them is rebuilt.
        """
        self.update_lines()

    def _update_points(self, ids) -> None:
        project = self.workspace.project
        for side in SIDES:
            changes = {pid: (self.point_marker(project.point(pid), side) if pid in project else None) for pid in ids}
            self.panes[side].markers.update_markers(changes)

    # ---- lines ----------------------------------------------------------------------------
    def update_lines(self) -> None:
        """The selected point's, the half-made pair's and (when shown) all epipolar lines."""
        selected = self.workspace.selected_point()
        pending: PendingPair | None = self.workspace.pending
        for side in SIDES:
            other = other_side(side)
            line = band = None
            if selected is not None and selected.xy(other) is not None:
                line = self.epipolar_line(other, selected.xy(other))
                band = self.epipolar_band(other, selected.xy(other))
            self.panes[side].set_selected_line(line)
            self.selected_bands[side].set_band(band)
            pending_line = band = None
            if pending is not None and pending.side == other:
                pending_line = self.epipolar_line(other, pending.xy)
                band = self.epipolar_band(other, pending.xy)
            self.panes[side].set_pending_line(pending_line)
            self.pending_bands[side].set_band(band)
        if self._hover is not None:  # a new solution: the hovered point's band too
            self.set_hover(*self._hover, force=True)
        self.update_all_lines()

    def update_all_lines(self) -> None:
        for side in SIDES:
            other = other_side(side)
            if self.show_all_lines and self.fundamental is not None:
                lines = [self.epipolar_line(other, p.xy(other)) for p in self.workspace.project
                         if p.xy(other) is not None]
                self.panes[side].set_all_lines([line for line in lines if line is not None])
            else:
                self.panes[side].set_all_lines(None)

    def set_show_all_lines(self, enabled: bool) -> None:
        self.show_all_lines = bool(enabled)
        self.update_all_lines()

    # ---- events -----------------------------------------------------------------------------
    def _on_project_changed(self, project) -> None:
        if self._project is not None:
            self._project.events.points_changed.disconnect(self._on_points_changed)
        self._project = project
        project.events.points_changed.connect(self._on_points_changed)
        self.rebuild()

    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        if kind == "reset" or point_id is None:
            self.rebuild()
            return
        ids = {point_id}
        if kind == "renamed":  # the event names the new id: the old one is the key the project lost
            ids |= {k for k in self.panes["left"].markers.point_ids() if k not in self.workspace.project}
            ids |= {k for k in self.panes["right"].markers.point_ids() if k not in self.workspace.project}
        self._update_points(ids)
        if self.workspace.pending is not None:  # the prediction follows the measured pairs
            for side in SIDES:
                self.panes[side].markers.update_markers(self._pending_markers(side))
        selected = self.workspace.selected_id
        if selected in ids:
            self.update_lines()
        elif self.show_all_lines:
            self.update_all_lines()

    def _on_solution_changed(self, solution) -> None:
        flagged = frozenset(self.workspace.misclick.suspicious_ids) if self.workspace.solved else frozenset()
        changed, self._flagged = flagged ^ self._flagged, flagged
        self._update_points(changed)
        for side in SIDES:
            self.panes[side].markers.update_markers({**self._epipole_marker(side), **self._pending_markers(side)})
        self.update_lines()

    def _on_pending_changed(self, old, new) -> None:
        for side in SIDES:
            self.panes[side].markers.update_markers(self._pending_markers(side))
        self.update_lines()

    def _on_selection_changed(self, old_id, new_id) -> None:
        self._update_points({pid for pid in (old_id, new_id) if pid is not None})
        self.update_lines()
