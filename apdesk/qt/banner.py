"""The guiding banner above the panes: what to click next, or what is wrong.

:func:`banner_state` reads the workspace (points, solution, mis-click check, half-made pair)
and the panes (loading, empty) and returns a style and one sentence; the window shows it in an
:class:`ElidedLabel` (on two lines in a smaller font when it is too long for one) whenever one of
them changes.
"""

from __future__ import annotations

import math

from PySide6.QtCore import QSize, Qt
from PySide6.QtGui import QFont, QFontMetrics
from PySide6.QtWidgets import QLabel, QSizePolicy, QWidget

from apdesk.core.correlation import MIN_POINTS
from apdesk.core.misclick import MIN_POINTS_TO_CHECK, NOT_ENOUGH_REDUNDANCY
from apdesk.project.model import SIDES
from apdesk.project.workspace import Workspace

#: From this many points on the mis-click check runs: the recommended number.
RECOMMENDED_POINTS = MIN_POINTS_TO_CHECK

BANNER_STYLES = {
    "guide": "background: #1f4e79; color: white;",
    "pending": "background: #2e6b34; color: white;",
    "ok": "background: #263238; color: #c8e6c9;",
    "warn": "background: #8a5a00; color: white;",
    "error": "background: #8b1e1e; color: white;",
}


class ElidedLabel(QLabel):
    """A label of constant height that never widens its layout.

    A text too long for one line is shown on two lines in a smaller font (``small_scale`` times the
    label's font); what does not fit even so ends in "…". :meth:`text` is the full text (also the
    tooltip), :meth:`shown_lines` what is painted. :meth:`two_line_height` is the height that holds
    either form, so that a longer text never shifts what lies below the label.
    """

    def __init__(self, parent: QWidget | None = None, small_scale: float = 0.78) -> None:
        super().__init__(parent)
        self._full = ""
        self._small_scale = small_scale
        self._font = QFont(self.font())
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)

    def setFont(self, font: QFont) -> None:  # Qt override
        self._font = QFont(font)
        super().setFont(font)
        self._elide()

    def setText(self, text: str) -> None:  # Qt override
        self._full = text
        self.setToolTip(text.strip())
        self._elide()

    def text(self) -> str:  # Qt override
        return self._full

    def shown_lines(self) -> list[str]:
        """The painted text, line by line."""
        return QLabel.text(self).split("\n")

    def small_font(self) -> QFont:
        small = QFont(self._font)
        small.setPointSizeF(self._font.pointSizeF() * self._small_scale)
        return small

    def two_line_height(self, padding: int) -> int:
        """Height [px] for one line of the label's font or two of the small font, ``padding`` above and below."""
        lines = max(QFontMetrics(self._font).height(), 2 * QFontMetrics(self.small_font()).lineSpacing())
        return lines + 2 * padding + 2

    def minimumSizeHint(self) -> QSize:  # Qt override
        return QSize(0, super().minimumSizeHint().height())

    def resizeEvent(self, ev) -> None:  # Qt override
        super().resizeEvent(ev)
        self._elide()

    def _elide(self) -> None:
        width = max(self.contentsRect().width() - 24, 0)  # the style sheet's side padding
        if QFontMetrics(self._font).horizontalAdvance(self._full) <= width:
            QLabel.setFont(self, self._font)
            QLabel.setText(self, self._full)
            return
        small = self.small_font()
        metrics = QFontMetrics(small)
        text = self._full.lstrip(" ")
        indent = self._full[:len(self._full) - len(text)]  # the caller's left margin, kept on both lines
        words = text.split(" ")
        words[0] = indent + words[0]
        first = 0  # how many words fill the first line
        while first < len(words) and metrics.horizontalAdvance(" ".join(words[:first + 1])) <= width:
            first += 1
        if first == 0:  # one word wider than the label
            lines = [metrics.elidedText(self._full, Qt.TextElideMode.ElideRight, width)]
        else:
            rest = indent + " ".join(words[first:]).strip()
            lines = [" ".join(words[:first]).rstrip(), metrics.elidedText(rest, Qt.TextElideMode.ElideRight, width)]
        QLabel.setFont(self, small)
        QLabel.setText(self, "\n".join(line for line in lines if line.strip()))


def banner_state(workspace: Workspace, panes: dict, has_epipolar_line: bool) -> tuple[str, str]:
    """``(style, text)`` of the banner: a key of :data:`BANNER_STYLES` and one line."""
    project, pending, solution = workspace.project, workspace.pending, workspace.solution
    loading = [s for s in SIDES if panes[s].loading]
    if loading and pending is None:
        figures = [panes[s].load_percent for s in loading]
        figure = f" {int(sum(max(f, 0) for f in figures) / len(figures))} %" if max(figures) >= 0 else ""
        which = " and ".join(loading)
        return "guide", (f"Loading the {which} photograph{'s' if len(loading) > 1 else ''}…{figure}"
                         "   (Cancel in the status bar)")
    missing = [s for s in SIDES if panes[s].pyramid is None and not panes[s].loading]
    if missing and not len(project):
        which = " and ".join(missing)
        return "guide", (f"Open the {which} photograph{'s' if len(missing) > 1 else ''} "
                         "(File ▸ Open … image, or drop the files on the panes)")
    if missing and pending is None:  # points, but nothing to click on
        which = " and ".join(missing)
        plural = "s are" if len(missing) > 1 else " is"
        return "warn", (f"The {which} photograph{plural} not shown — open {'them' if len(missing) > 1 else 'it'} "
                        "(File ▸ Open … image, or drop on the pane) to measure; the solution uses the "
                        "stored points")
    if pending is not None:
        name = pending.role or f"point {pending.point_id}"
        hint = " — it lies on the green line" if has_epipolar_line else ""
        return "pending", f"Now click {name} in the {pending.other} image{hint}   (Esc cancels)"
    role = project.next_basic_role()
    if role is not None:
        existing = project.basic_point(role)
        side = "right" if existing is not None and existing.left is not None else "left"
        return "guide", f"Click basic point {role} in the {side} image"
    n = workspace.used_point_count()
    next_id = workspace.next_id()
    if n < MIN_POINTS:
        return "guide", (f"Click point {next_id} in one image, then in the other — {MIN_POINTS - n} more "
                         f"needed for a solution ({RECOMMENDED_POINTS}+ recommended)")
    if solution is None:
        return "guide", f"{n} points measured — solving…"
    if not solution:
        message = getattr(solution, "error_message", "") or "the orientation could not be solved"
        return "error", f"No solution: {message}"
    rms = getattr(solution, "rms_epipolar_px", None)
    rms_text = f"rms {float(rms):.2f} px" if isinstance(rms, (int, float)) and math.isfinite(rms) else "solved"
    suspicious = workspace.suspicious_points()
    if suspicious:
        names = ", ".join(f"{pid} ({r:.1f} px)" if math.isfinite(r) else pid for pid, r in suspicious[:4])
        more = f" and {len(suspicious) - 4} more" if len(suspicious) > 4 else ""
        return "warn", (f"Solved from {n} points, {rms_text} — suspicious: {names}{more}; "
                        "re-measure, fine-tune it by correlation (F) or make it a check point (Ctrl+K)")
    if n < RECOMMENDED_POINTS:
        return "warn", (f"Solved from {n} points, {rms_text} — {NOT_ENOUGH_REDUNDANCY}: measure at least "
                        f"{RECOMMENDED_POINTS - n} more (next: {next_id})")
    note = workspace.misclick_note
    if note:
        return "warn", f"Solved from {n} points, {rms_text} — {note} (next: {next_id})"
    return "ok", f"Solved from {n} points, {rms_text} — click to add point {next_id}"
