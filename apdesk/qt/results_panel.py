"""The results panel: section 4 of the paper, step by step, for the points measured.

A read-only rich-text view (selectable, so students can copy numbers) of a
:class:`~apdesk.core.stereo.StereoSolution` as the paper's items a–i
(:func:`apdesk.qt.results_steps.section4_steps`): object affine coordinates (a); A_v′, A_v″ and the
u′/u″ table (b); Z, det Z, the singular values of Z and the epipoles (c); y_A, μ′, μ″ and the centres
(d); ȳ, M̄ → M and the object coordinates (e); the normal case 3.2 with u_N3, μ_N, w′0 → z_N (f),
T′, T″, u_N, Z_N (g) and the model from it (h); the normal case 3.3 with z_N, τ, T′, T″, μ_N,
centres, u_N, A′, A″ and the display table, and both methods side by side (i). Every symbol, name
and equation number comes from :data:`apdesk.project.labels.LABELS`, the table the report and the
CLI use. Matrices and tables open and close with a click on their symbol; a precision switch shows
six significant digits, the paper's printed digits, or every digit (the shortest text that reads
back as the same float). Below that: the quality of the fit (rms, σ₀ and its degrees of freedom,
the estimator, conditioning) and the diagnostics.

Before eight homologous points it says how many are still needed and shows what can already be
computed (A_v′, A_v″ and u′, u″ of item b); a failed solve shows the solution's message naming the
problem and what to do. Every number goes through :func:`format_number` /
:func:`~apdesk.qt.results_steps.format_value`, which never write NaN or inf.
"""

from __future__ import annotations

import html
from typing import Any, Sequence
from urllib.parse import quote, unquote

import numpy as np
from PySide6.QtCore import QEvent, Qt, QTimer, QUrl, Signal
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QTextBrowser, QToolButton, QVBoxLayout, QWidget

from apdesk.core.correlation import MIN_POINTS
from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, MIN_POINTS_TO_CHECK
from apdesk.project.labels import LABELS
from apdesk.project.workspace import Workspace
from apdesk.qt.results_steps import (DEFAULT_PRECISION, MAX_TABLE_ROWS, PRECISIONS, DeferredTable, Quantity, Step,
                                     denoised, early_steps, format_number, format_value, section4_steps)

__all__ = ["ResultsPanel", "format_number", "MIN_POINTS", "RECOMMENDED_POINTS", "ADVICE", "LABELLED_KEYS"]

#: Recommended: with exactly 8 the solution has no redundancy and is fragile; from 12 on
#: the mis-click check runs.
RECOMMENDED_POINTS = MIN_POINTS_TO_CHECK
#: The keys of :data:`~apdesk.project.labels.LABELS` the panel labels its quantities with (every one of
#: them, symbol and citation, from that table).
LABELLED_KEYS = ("object_affine", "A_v_left", "A_v_right", "u_left", "Z", "det_Z", "epipole_left", "epipole_right",
                 "F", "axis_point", "mu_left", "centre_left", "mu_right", "centre_right", "model",
                 "model_to_object_affine", "object", "uN3_left", "mu_N_left", "w_left", "z_N_32", "uN3_right",
                 "mu_N_right", "T_left", "T_right", "u_N", "Z_N", "model_normal_case", "z_N", "tau_33",
                 "A_left", "A_right", "display", "T_33", "normal_plane_projectivity", "conditioning")

#: Following the workspace, the panel renders the newest solution once no other has come for this long (ms):
#: the panes paint the click first, the panel follows; a drag of a marker (a solve every move) or a quick run of
#: clicks renders it once, when they pause. (Rendering at most every 30 ms, 10-30 ms each time, took a third to
#: all of the GUI thread during a drag and landed on the next click or hover.)
RENDER_DELAY_MS = 200

#: The matrices open when the panel first shows a solution (the rest opens on a click).
DEFAULT_OPEN = frozenset({"Z", "model_to_object_affine", "T_left@3.3", "T_right@3.3"})

#: What to do, for the error codes of the solve whose message does not say it already
#: (the diagnosis' issues and most solve messages name the remedy themselves).
ADVICE = {
    "duplicate_point": "Delete one of the two points, or re-measure it.",
    "coincident_basic_points": "Re-measure the basic points: each must be a different point, in both images.",
    "excluded_basic_point": "Untick \u201ccheck\u201d for the basic points: G0…G3 always enter the solve.",
    "point_at_infinity": "Re-measure that point or make it a check point.",
    "bad_setting": "Correct or clear the axis point y_A in the project settings.",
    "duplicate_id": "Rename one of the points.",
    "duplicate_role": "Give each of G0…G3 to one point only.",
}


def _html_number(value: Any, **kw: Any) -> str:
    return html.escape(format_number(value, missing="–", **kw))


def _get(obj: Any, *paths: str) -> Any:
    """The first attribute path (``"a.b"``) of ``obj`` that exists and is not None."""
    for path in paths:
        cur = obj
        for name in path.split("."):
            if cur is None:
                break
            cur = cur.get(name) if isinstance(cur, dict) else getattr(cur, name, None)
        if cur is not None:
            return cur
    return None


class ResultsPanel(QWidget):
    """Shows a stereo solution as section 4's steps a–i (or why there is none) in a selectable text view.

    Parameters
    ----------
    workspace : Workspace, optional
        When given, the panel follows it: every ``solution_changed`` shows the solution with the
        workspace's mis-click check and the project's object coordinates and settings
        (:meth:`show_workspace`).

    Attributes
    ----------
    precision : str
        A key of :data:`~apdesk.qt.results_steps.PRECISIONS` (``"six"``, ``"paper"``, ``"full"``).
    opened : set of str
        Anchors (:attr:`Quantity.anchor`) of the matrices and tables shown open.
    steps : list of Step
        What is shown (empty before the first solution).

    Slots
    -----
    show_workspace(workspace)
    show_solution(solution, n_points=None, suspicious=None, threshold=None, check_note="", object_xyz=None,
                  settings=None, measured=None)
    set_precision(key)
    open_all(), close_all(), toggle(anchor)
    clear()

    Signals
    -------
    point_activated(str)
        The operator clicked a point id in the "Suspicious points" line.
    """

    point_activated = Signal(str)

    def __init__(self, parent: QWidget | None = None, workspace: Workspace | None = None) -> None:
        super().__init__(parent)
        self.view = QTextBrowser(self)
        self.view.setOpenLinks(False)
        self.view.setReadOnly(True)
        self.view.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse
                                          | Qt.TextInteractionFlag.TextSelectableByKeyboard
                                          | Qt.TextInteractionFlag.LinksAccessibleByMouse)
        self.view.anchorClicked.connect(self._on_anchor)
        # a scroll bar that comes and goes would lay the text out twice per render (half its cost)
        self.view.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOn)
        self.precision_box = QComboBox(self)
        for key, text in PRECISIONS.items():
            self.precision_box.addItem(text, key)
        self.precision_box.setToolTip("Digits of every number: six significant, as printed in the paper, or all")
        self.precision_box.currentIndexChanged.connect(
            lambda _i: self.set_precision(self.precision_box.currentData()))
        self.open_all_button = QToolButton(self)
        self.open_all_button.setText("Open all")
        self.open_all_button.setToolTip("Show every matrix and table of the steps a–i")
        self.open_all_button.clicked.connect(self.open_all)
        self.close_all_button = QToolButton(self)
        self.close_all_button.setText("Close all")
        self.close_all_button.clicked.connect(self.close_all)
        bar = QHBoxLayout()
        bar.setContentsMargins(4, 2, 4, 2)
        bar.addWidget(QLabel("Digits:"))
        bar.addWidget(self.precision_box)
        bar.addStretch(1)
        bar.addWidget(self.open_all_button)
        bar.addWidget(self.close_all_button)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addLayout(bar)
        layout.addWidget(self.view)
        self.precision = DEFAULT_PRECISION
        self.opened: set[str] = set(DEFAULT_OPEN)
        self.steps: list[Step] = []
        self._render: tuple = ()  # what show_* was last asked to show (re-rendered on a switch)
        self._suspicious: list[tuple[str, float]] = []
        self._threshold: float | None = None
        self._check_note = ""
        self.clear()
        self.workspace = workspace
        # Following the workspace, the panel renders RENDER_DELAY_MS after the last solution (the newest one),
        # after the panes painted it, and only while it is on screen (a hidden panel, or a tab behind the points
        # in the compact layout, costs nothing; it catches up when shown or raised).
        self._stale = False
        self._render_timer = QTimer(self)
        self._render_timer.setSingleShot(True)
        self._render_timer.setInterval(RENDER_DELAY_MS)
        self._render_timer.timeout.connect(self._flush)
        self.view.viewport().installEventFilter(self)
        if workspace is not None:
            events = workspace.events
            events.solution_changed.connect(self._on_solution_changed)
            # the workspace is plain Python and may outlive the window: stop listening when the panel goes
            on_solution = self._on_solution_changed
            self.destroyed.connect(lambda *_: events.solution_changed.disconnect(on_solution))
            self.show_workspace(workspace)

    def _on_solution_changed(self, _solution: Any) -> None:
        self._schedule()

    def _schedule(self) -> None:
        self._stale = True
        if self.on_screen():
            self._render_timer.start()  # (re)started: once the solutions pause

    def on_screen(self) -> bool:
        """Shown and not a tab behind another dock (Qt moves those off the window: no visible region)."""
        return self.isVisible() and not self.visibleRegion().isEmpty()

    def eventFilter(self, watched, event) -> bool:  # Qt override: a raised tab paints; catch up with it
        if event.type() == QEvent.Type.Paint and self._stale and not self._render_timer.isActive():
            self._render_timer.start()
        return False

    def _flush(self) -> None:
        if self._stale and self.workspace is not None:
            self._stale = False
            self.show_workspace(self.workspace)

    def showEvent(self, event) -> None:  # Qt override: catch up with the solves made while hidden
        super().showEvent(event)
        self._flush()

    def _on_anchor(self, url: QUrl) -> None:
        if url.scheme() == "point":
            self.point_activated.emit(unquote(url.path()))
        elif url.scheme() == "toggle":
            self.toggle(unquote(url.path()))

    # ---- public ----------------------------------------------------------------
    def clear(self) -> None:
        self.steps = []
        self._render = ()
        self._set_html(self._status_html("No points yet", self._needed_text(0), "info"))

    def show_workspace(self, workspace: Workspace) -> None:
        """Show the workspace's solution with its mis-click check (nothing measured: the start text)."""
        self._stale = False
        project = workspace.project
        points = list(project)
        object_xyz = {p.id: p.object_xyz for p in points if p.object_xyz is not None}
        measured = ([p.id for p in points], [p.role for p in points], [p.left for p in points],
                    [p.right for p in points])
        n_points = workspace.used_point_count()
        if workspace.solution is None or not points:
            self.clear()  # nothing measured yet: no "failure" to report
            return
        check = workspace.misclick
        self.show_solution(workspace.solution, n_points, suspicious=workspace.suspicious_points(),
                           threshold=check.threshold_px if workspace.solved else None,
                           check_note=workspace.misclick_note, object_xyz=object_xyz,
                           settings=dict(project.settings), measured=measured)

    def text(self) -> str:
        """The panel as plain text (what a copy of everything gives), up to date with the workspace."""
        self._flush()
        return self.view.toPlainText()

    def show_solution(self, solution: Any, n_points: int | None = None,
                      suspicious: Sequence[tuple[str, float]] | None = None,
                      threshold: float | None = None, check_note: str = "",
                      object_xyz: dict[str, Any] | None = None, settings: dict[str, Any] | None = None,
                      measured: tuple | None = None) -> None:
        """Show a :class:`StereoSolution` (``None``: nothing solved yet).

        Parameters
        ----------
        solution : StereoSolution or None
        n_points : int, optional
            Homologous points measured in both images and used (basic points
            included); read from the solution when not given.
        suspicious : sequence of (id, residual px), optional
            Points flagged for a large residual, with the re-fitted residual that was
            judged (:meth:`Workspace.suspicious_points`), worst first.
        threshold : float, optional
            The residual in pixels above which a point of low leverage is flagged
            (the test itself is on the studentised residual, see
            :func:`apdesk.core.misclick.flag_large_residuals`).
        check_note : str, optional
            Why the mis-click check did not run (:attr:`Workspace.misclick_note`,
            e.g. "not enough redundancy to check for mis-clicks (10 points, 12
            needed)"); shown where the suspicious points would be.
        object_xyz : dict id -> (X, Y, Z), optional
            Known object coordinates (item a).
        settings : dict, optional
            The project's settings (the fifth point of M̄ → M, item e).
        measured : (ids, roles, left, right), optional
            The measured points: before eight of them, item b is computed from these.
        """
        self._suspicious = [(str(pid), float(r)) for pid, r in (suspicious or [])]
        self._threshold = threshold
        self._check_note = str(check_note or "").strip()
        if n_points is None:
            n_points = _get(solution, "points_used")
        n = int(n_points) if isinstance(n_points, (int, np.integer)) else None
        self._render = (solution, n, object_xyz, settings, measured)
        self.steps = []
        if solution is None or not bool(solution):
            code = str(_get(solution, "error_code") or "")
            if measured is not None and (solution is None or code == "too_few_points"):
                self.steps = early_steps(*measured)
            if solution is None:
                self._set_html(self._status_html("Not solved", self._needed_text(n or 0), "info")
                               + self._steps_html(early=True))
            else:
                self._set_html(self._failure_html(solution, n))
            return
        self.steps = section4_steps(solution, object_xyz, settings)
        self._set_html(self._solution_html(solution, n))

    def set_precision(self, key: str) -> None:
        """Show every number with the precision ``key`` (``"six"``, ``"paper"`` or ``"full"``)."""
        if key not in PRECISIONS:
            raise ValueError(f"unknown precision {key!r}; one of {', '.join(PRECISIONS)}")
        if key == self.precision:
            return
        self.precision = key
        index = self.precision_box.findData(key)
        if index != self.precision_box.currentIndex():
            self.precision_box.setCurrentIndex(index)  # calls back here: the same key, nothing to do
        self._refresh()

    def toggle(self, anchor: str) -> None:
        """Open a closed matrix or table (close an open one)."""
        self.opened ^= {anchor}
        self._refresh()

    def open_all(self) -> None:
        self._flush()
        self.opened = {q.anchor for step in self.steps for q in step.quantities if q.opens}
        self._refresh()

    def close_all(self) -> None:
        self.opened = set()
        self._refresh()

    def quantity(self, anchor: str) -> Quantity | None:
        """The shown quantity of ``anchor`` (``"Z"``, ``"T_left@3.3"``…), ``None`` when not shown."""
        self._flush()
        return next((q for step in self.steps for q in step.quantities if q.anchor == anchor), None)

    def _refresh(self) -> None:
        """Render the last solution again (a switch of precision, an opened table): no solve, no rebuild."""
        if self._stale:  # a newer solution waits: render that one
            self._flush()
            return
        if not self._render:
            return
        solution, n, *_ = self._render
        scroll = self.view.verticalScrollBar().value()
        if solution is None:
            self._set_html(self._status_html("Not solved", self._needed_text(n or 0), "info")
                           + self._steps_html(early=True))
        elif not bool(solution):
            self._set_html(self._failure_html(solution, n))
        else:
            self._set_html(self._solution_html(solution, n))
        self.view.verticalScrollBar().setValue(scroll)

    # ---- html pieces -------------------------------------------------------------
    def _set_html(self, body: str) -> None:
        style = ("<style>h3{margin:8px 0 2px 0;} h4{margin:6px 0 1px 0;} td{padding:0 6px;} "
                 ".sym{font-style:italic;} .ok{color:#2f9e44;} .warn{color:#d9870b;} .bad{color:#e03131;} "
                 "a.toggle{text-decoration:none;} p.q{margin:1px 0 1px 8px;} pre{margin:0 0 4px 18px;} "
                 "</style>")
        self.view.setHtml(style + body)

    @staticmethod
    def _needed_text(n: int) -> str:
        if n >= MIN_POINTS:
            return ""
        missing = MIN_POINTS - n
        word = "point" if missing == 1 else "points"
        return (f"{missing} more homologous {word} needed ({RECOMMENDED_POINTS} or more recommended). "
                "Basic points G0…G3 count; each point must be measured in both images.")

    @staticmethod
    def _status_html(title: str, detail: str, kind: str) -> str:
        out = f'<h3 class="{kind}">{html.escape(title)}</h3>'
        if detail:
            out += f"<p>{html.escape(detail)}</p>"
        return out

    def _failure_html(self, solution: Any, n: int | None) -> str:
        code = str(_get(solution, "error_code") or "")
        message = str(_get(solution, "error_message") or "").strip()
        if code == "too_few_points":
            out = self._status_html("Not enough points", self._needed_text(n if n is not None else 0), "info")
            out += f"<p><small>{html.escape(message)}</small></p>" if message else ""
            return out + self._steps_html(early=True)
        issues = self._critical_issues(solution)
        if issues and (not message or message.startswith("critical configuration")):
            # The diagnosis names the problem and the remedy better than a bare code.
            message = "; ".join(issues)
        out = self._status_html("No solution", message or "The orientation could not be solved.", "bad")
        if code in ADVICE:
            out += f"<p><b>What to do:</b> {html.escape(ADVICE[code])}</p>"
        out += self._diagnostics_html(solution, skip_critical=bool(issues))
        return out

    @staticmethod
    def _critical_issues(solution: Any) -> list[str]:
        diag = _get(solution, "diagnosis")
        return [str(i.message) for i in (_get(diag, "issues") or [])
                if getattr(i, "severity", "") == "critical" and getattr(i, "message", "")]

    def _solution_html(self, s: Any, n: int | None) -> str:
        parts: list[str] = []
        rms = _get(s, "rms_epipolar_px")
        used = n if n is not None else _get(s, "points_used")
        status = f"Solved with {used} points" if used is not None else "Solved"
        if rms is not None and format_number(rms):
            status += f", rms {format_number(rms, 2)} px"
        sigma0 = _get(s, "estimate.sigma0_px")
        if format_number(sigma0) and int(_get(s, "estimate.dof") or 0) > 0:
            status += f", σ₀ {format_number(sigma0, significant=3)} px"
        kind = "warn" if self._suspicious else "ok"
        note = ""
        diag_codes = [getattr(i, "code", "") for i in (_get(s, "diagnosis.issues") or [])]
        if isinstance(used, (int, np.integer)) and used < RECOMMENDED_POINTS:
            kind = "warn"
            if "too_few_points" not in diag_codes:  # the diagnosis says it otherwise
                note = (f"Only {used} points: {RECOMMENDED_POINTS} or more are recommended "
                        f"(with exactly {MIN_POINTS} the solution has no redundancy and is fragile).")
        parts.append(self._status_html(status, note, kind))
        parts.append(self._suspicious_html())
        parts.append(self._steps_html())
        parts.append("<h3>Quality</h3>")
        parts.append(self._quality_html(s, used, rms))
        parts.append(self._diagnostics_html(s))
        return "".join(parts)

    # ---- the steps a–i -------------------------------------------------------------
    def _steps_html(self, early: bool = False) -> str:
        if not self.steps:
            return ""
        head = ("<h3>What can be computed already</h3>" if early else
                "<h3>Section 4 of the paper, for these points</h3>")
        out = [head]
        for step in self.steps:
            out.append(f"<h4>{step.item}) {html.escape(step.title)}</h4>")
            if step.missing and not step.quantities:
                out.append(f"<p class='q warn'><small>{html.escape(step.missing)}</small></p>")
            for q in step.quantities:
                out.append(self._quantity_html(q))
            if step.missing and step.quantities:
                out.append(f"<p class='q warn'><small>{html.escape(step.missing)}</small></p>")
        return "".join(out)

    def _cell(self, value: Any, q: Quantity) -> str:
        return format_value(value, self.precision, q.decimals)

    def _quantity_html(self, q: Quantity) -> str:
        label = q.label
        symbol = html.escape(q.symbol) if q.symbol else label.html
        if q.method in ("3.2", "3.3"):  # T′, u_N, μ_N… of both normal cases: say which
            symbol += f" [{q.method}]"
        caption = html.escape(q.name or label.name)
        reference = "" if q.name else label.reference()
        if reference:
            caption += f" {html.escape(reference)}"
        note = f"<br><small>{html.escape(q.note)}</small>" if q.note else ""
        if not q.opens:
            if q.kind == "text":
                value = html.escape(str(q.value))
            elif q.kind == "scalar":
                value = html.escape(self._cell(q.value, q))
            else:
                cells = [self._cell(v, q) for v in denoised(np.asarray(q.value, dtype=float)).ravel()]
                value = "(" + ", ".join(html.escape(c) for c in cells) + ")"
            return (f"<p class='q'><span class='sym'>{symbol}</span> = <span style='white-space:nowrap'>{value}"
                    f"</span> <small>— {caption}</small>{note}</p>")
        is_open = q.anchor in self.opened
        arrow = "▾" if is_open else "▸"
        if q.kind == "matrix":
            size = f"{q.value.shape[0]} × {q.value.shape[1]}"
        elif isinstance(q, DeferredTable) and not is_open and not q.built:
            size = "one row per point"  # computed when opened: closed, it costs nothing
        else:
            size = f"{len(q.rows)} rows"
        out = (f"<p class='q'><a class='toggle' href='toggle:{quote(q.anchor, safe='')}'>{arrow} "
               f"<span class='sym'>{symbol}</span></a> <small>({size}) — {caption}</small>{note}</p>")
        if is_open:
            out += f"<pre>{html.escape(self._block_text(q))}</pre>"
            if label.note:
                out += f"<p class='q'><small>Errata: {html.escape(label.note)}</small></p>"
        return out

    def _block_text(self, q: Quantity) -> str:
        """A matrix (one row per line, columns aligned) or a table (heading, one point per line)."""
        values = np.asarray(q.value, dtype=float)
        if q.kind == "matrix":
            cells = [[self._cell(v, q) for v in row] for row in values]
            width = max(len(c) for row in cells for c in row)
            return "\n".join("  ".join(c.rjust(width) for c in row) for row in cells)
        shown = values[:MAX_TABLE_ROWS]
        cells = [[self._cell(v, q) for v in row] for row in shown]
        names = [str(r) for r in q.rows[:MAX_TABLE_ROWS]]
        width = max([len(c) for row in cells for c in row] + [len(c) for c in q.columns] + [1])
        id_width = max([len(r) for r in names] + [2])
        lines = [" " * id_width + "  " + "  ".join(c.rjust(width) for c in q.columns)]
        lines += [name.ljust(id_width) + "  " + "  ".join(c.rjust(width) for c in row)
                  for name, row in zip(names, cells)]
        if len(values) > MAX_TABLE_ROWS:
            lines.append(f"… {len(values) - MAX_TABLE_ROWS} more rows (apdesk report lists them all)")
        return "\n".join(lines)

    # ---- the rest -------------------------------------------------------------------
    def _suspicious_html(self) -> str:
        """One line naming the flagged points (links that select them), worst first.

        When the mis-click check could not run, the same place says why.
        """
        if not self._suspicious:
            if not self._check_note:
                return ""
            note = self._check_note[0].upper() + self._check_note[1:]
            return (f"<p class='warn'><b>Mis-click check:</b> {html.escape(note)}<br>"
                    "<small>No point is flagged, but a mis-click would not show: "
                    "measure more points.</small></p>")
        items = []
        for pid, r in self._suspicious:
            value = format_number(r, 2)
            link = f"<a href='point:{quote(pid, safe='')}'>{html.escape(pid)}</a>"
            items.append(f"{link} ({value} px)" if value else link)
        percent = format_number(100.0 * FALSE_ALARM_PROBABILITY, significant=2)
        limit = format_number(self._threshold, 2)
        limit_text = f" (for a point of low leverage: a residual above {limit} px)" if limit else ""
        return (f"<p class='bad'><b>Suspicious points:</b> {', '.join(items)}<br>"
                f"<small>studentised residual above the {percent} % limit{limit_text}, against the "
                "correlation of the other points — a mis-click? Re-measure, or make it a check point "
                "(Ctrl+K).</small></p>")

    @staticmethod
    def _quality_html(s: Any, used: Any, rms: Any) -> str:
        rows = [("rms", f"{_html_number(rms, decimals=2)} px", "epipolar residuals of the points used"),
                ("n", _html_number(used, decimals=0), "homologous points used (basic points included)")]
        est = _get(s, "estimate")
        if est is not None:
            method = str(_get(est, "method") or "")
            iterations = _get(est, "iterations")
            how = ("the paper's linear least squares" if method == "linear" else
                   f"minimum geometric (Sampson) error, {int(iterations or 0)} iterations"
                   + ("" if _get(est, "converged") or not iterations else ", not converged"))
            rows.append(("estimator", html.escape(method or "–"), how))
            sigma0 = _get(est, "sigma0_px")
            dof = int(_get(est, "dof") or 0)
            rows.append(("σ₀", f"{_html_number(sigma0, significant=3)} px" if format_number(sigma0) else "–",
                         f"a-posteriori standard deviation of a measured coordinate, {dof} degrees of freedom"
                         if dof > 0 else "no redundancy: σ₀ unknown, no epipolar bands"))
            if method != "linear" and _get(s, "rms_linear_px") is not None:
                rows.append(("rms linear", f"{_html_number(_get(s, 'rms_linear_px'), decimals=2)} px",
                             "epipolar residuals of the paper's linear estimate, for comparison"))
        rms_check = _get(s, "rms_excluded_px")
        if rms_check is not None:
            rows.append(("rms check", f"{_html_number(rms_check, decimals=2)} px",
                         "epipolar residuals of the check points (not used in the solve)"))
        conditioning = LABELS["conditioning"]
        rows.append((conditioning.html, _html_number(_get(s, "conditioning", "diagnosis.conditioning"), significant=3),
                     f"{conditioning.name} {conditioning.reference()}".strip()))
        body = "".join(f"<tr><td><span class='sym'>{a}</span> = {b}</td><td><small>{html.escape(c)}</small></td></tr>"
                       for a, b, c in rows)
        return f"<table cellspacing='0'>{body}</table>"

    @staticmethod
    def _diagnostics_html(s: Any, skip_critical: bool = False) -> str:
        """The diagnosis' issues (critical, weak) and the solve's warnings, as a list."""
        lines = []
        for issue in _get(s, "diagnosis.issues") or []:
            severity = str(getattr(issue, "severity", ""))
            if skip_critical and severity == "critical":
                continue
            message = str(getattr(issue, "message", "") or getattr(issue, "code", ""))
            kind = "bad" if severity == "critical" else "warn"
            label = "critical" if severity == "critical" else "weak"
            lines.append(f"<li class='{kind}'><b>{label}:</b> {html.escape(message)}</li>")
        said = {str(getattr(i, "message", "")) for i in _get(s, "diagnosis.issues") or []}
        for warning in _get(s, "warnings") or []:
            if str(warning) not in said:  # the solve repeats weak issues as warnings
                lines.append(f"<li class='warn'>{html.escape(str(warning))}</li>")
        return f"<p><b>Diagnostics</b></p><ul>{''.join(lines)}</ul>" if lines else ""
