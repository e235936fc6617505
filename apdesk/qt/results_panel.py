"""The results panel: the solved orientation with the paper's symbols.

A read-only rich-text view (selectable, so students can copy numbers) of a
:class:`~apdesk.core.stereo.StereoSolution`: the correlation matrix Z
(u′ᵀ Z u″ = 0, Eq. 2.1.4), the pixel form F, the epipoles, the bundle parameters
μ′, μ″ and centres y′₀, y″₀ of the relative orientation (2.3), the axis point y_A,
the normal case z_N, τ′, τ″, T′, T″ (3.3), the rms of the epipolar residuals, the
number of points used and the conditioning figure σ₈/σ₁ with the diagnostics.

Before eight homologous points it says how many are still needed; a failed solve
shows the solution's message naming the problem and what to do. Every number goes
through :func:`format_number`, which never writes NaN or inf.
"""

from __future__ import annotations

import html
import math
from typing import Any, Sequence
from urllib.parse import quote, unquote

import numpy as np
from PySide6.QtCore import Qt, QUrl, Signal
from PySide6.QtWidgets import QTextBrowser, QVBoxLayout, QWidget

from apdesk.core.conventions import is_at_infinity
from apdesk.core.correlation import MIN_POINTS
from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, MIN_POINTS_TO_CHECK
from apdesk.project.workspace import Workspace

__all__ = ["ResultsPanel", "format_number", "MIN_POINTS", "RECOMMENDED_POINTS", "ADVICE"]

#: Recommended: with exactly 8 the solution has no redundancy and is fragile; from 12 on
#: the mis-click check runs.
RECOMMENDED_POINTS = MIN_POINTS_TO_CHECK
#: Matrix entries below this fraction of the largest one are rounding noise (shown as 0).
NOISE_FRACTION = 1e-12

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


def format_number(value: Any, decimals: int | None = None, significant: int = 6, missing: str = "") -> str:
    """The one number formatter of the GUI: refuses non-finite numbers.

    Parameters
    ----------
    value : number or None
    decimals : int, optional
        Fixed decimals (e.g. 2 for pixels). Default: ``significant`` significant digits.
    significant : int
    missing : str
        Returned for ``None``, non-numbers, NaN and ±inf (never "nan").
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        return missing
    if not math.isfinite(v):
        return missing
    if decimals is not None:
        text = f"{v:.{decimals}f}"
    else:
        text = f"{v:.{significant}g}"  # "1.23457e-07": copies into Python or a spreadsheet as is
    if text.startswith("-") and float(text) == 0:
        text = text[1:]  # no "-0.00"
    return text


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


def _array(value: Any, shape: tuple[int, ...]) -> np.ndarray | None:
    if value is None:
        return None
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return a.reshape(shape) if a.size == int(np.prod(shape)) else None


class ResultsPanel(QWidget):
    """Shows a stereo solution (or why there is none) in a selectable text view.

    Parameters
    ----------
    workspace : Workspace, optional
        When given, the panel follows it: every ``solution_changed`` shows the solution with the
        workspace's mis-click check (:meth:`show_workspace`).

    Slots
    -----
    show_workspace(workspace)
    show_solution(solution, n_points=None, suspicious=None, threshold=None, check_note="")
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
                                          | Qt.TextInteractionFlag.TextSelectableByKeyboard)
        self.view.setTextInteractionFlags(self.view.textInteractionFlags()
                                          | Qt.TextInteractionFlag.LinksAccessibleByMouse)
        self.view.anchorClicked.connect(self._on_anchor)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.view)
        self._suspicious: list[tuple[str, float]] = []
        self._threshold: float | None = None
        self._check_note = ""
        self.clear()
        self.workspace = workspace
        if workspace is not None:
            workspace.events.solution_changed.connect(lambda _solution: self.show_workspace(workspace))
            self.show_workspace(workspace)

    def _on_anchor(self, url: QUrl) -> None:
        if url.scheme() == "point":
            self.point_activated.emit(unquote(url.path()))

    # ---- public ----------------------------------------------------------------
    def clear(self) -> None:
        self._set_html(self._status_html("No points yet", self._needed_text(0), "info"))

    def show_workspace(self, workspace: Workspace) -> None:
        """Show the workspace's solution with its mis-click check (nothing measured: the start text)."""
        n_points = workspace.used_point_count()
        if workspace.solution is None or n_points == 0:
            self.clear()  # nothing measured yet: no "failure" to report
            return
        check = workspace.misclick
        self.show_solution(workspace.solution, n_points, suspicious=workspace.suspicious_points(),
                           threshold=check.threshold_px if workspace.solved else None,
                           check_note=workspace.misclick_note)

    def text(self) -> str:
        """The panel as plain text (what a copy of everything gives)."""
        return self.view.toPlainText()

    def show_solution(self, solution: Any, n_points: int | None = None,
                      suspicious: Sequence[tuple[str, float]] | None = None,
                      threshold: float | None = None, check_note: str = "") -> None:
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
        """
        self._suspicious = [(str(pid), float(r)) for pid, r in (suspicious or [])]
        self._threshold = threshold
        self._check_note = str(check_note or "").strip()
        if n_points is None:
            n_points = _get(solution, "points_used")
        n = int(n_points) if isinstance(n_points, (int, np.integer)) else None
        if solution is None:
            self._set_html(self._status_html("Not solved", self._needed_text(n or 0), "info"))
            return
        if not bool(solution):
            self._set_html(self._failure_html(solution, n))
            return
        self._set_html(self._solution_html(solution, n))

    # ---- html pieces -------------------------------------------------------------
    def _set_html(self, body: str) -> None:
        style = ("<style>h3{margin:8px 0 2px 0;} td{padding:0 6px;} .sym{font-style:italic;} "
                 ".ok{color:#2f9e44;} .warn{color:#d9870b;} .bad{color:#e03131;} "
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
            return out + (f"<p><small>{html.escape(message)}</small></p>" if message else "")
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

        parts.append("<h3>Correlation</h3>")
        parts.append(self._matrix_html("Z", _array(_get(s, "Z"), (3, 3)),
                                       "u′ᵀ Z u″ = 0, Eq. 2.1.4; affine image coordinates, z₁₀ = 1"))
        parts.append(self._matrix_html("F", _array(_get(s, "F"), (3, 3)),
                                       "[x′, y′, 1] F [x″, y″, 1]ᵀ = 0, pixels"))

        parts.append("<h3>Epipoles</h3>")
        parts.append(self._epipoles_html(s))

        parts.append("<h3>Relative orientation (2.3)</h3>")
        ro = _get(s, "relative_orientation", "ro")
        rows = [
            ("μ′", _get(ro, "mu_left"), 3, "bundle parameters (μ′₁, μ′₂, μ′₃) of the left image (1.3.5)"),
            ("μ″", _get(ro, "mu_right"), 3, "bundle parameters of the right image"),
            ("y′₀", _get(ro, "centre_left"), 3, "left projection centre, object affine coordinates"),
            ("y″₀", _get(ro, "centre_right"), 3, "right projection centre"),
            ("y_A", _get(s, "axis_point", "relative_orientation.axis_point"), 3,
             "point of the epipolar axis fixing the model"
             + (" (chosen by apdesk)" if _get(s, "axis_point_chosen") else " (from the settings)")),
        ]
        parts.append(self._vector_rows_html(rows))

        parts.append("<h3>Normal case (3.3)</h3>")
        nc = _get(s, "normal_case")
        if nc is not None and not bool(nc):
            msg = str(_get(nc, "error_message") or "the normal case could not be built")
            parts.append(f'<p class="warn">{html.escape(msg)}</p>')
        else:
            parts.append(self._vector_rows_html([
                ("z_N", _get(nc, "z_N"), 1, "parameter of the normal-case correlation Z_N (3.2.1)"),
                ("τ′", _get(nc, "tau_left"), 2, "(τ′₁, τ′₂) of T′ (3.1.2)"),
                ("τ″", _get(nc, "tau_right"), 2, "(τ″₁, τ″₂) of T″"),
            ]))
            parts.append(self._matrix_html("T′", _array(_get(nc, "T_left"), (3, 3)), "τ u_N = T′ u′, Eq. 3.1.1"))
            parts.append(self._matrix_html("T″", _array(_get(nc, "T_right"), (3, 3)), "τ u_N = T″ u″"))

        parts.append(self._object_html(_get(s, "object_transform")))
        parts.append("<h3>Quality</h3>")
        parts.append(self._quality_html(s, used, rms))
        parts.append(self._diagnostics_html(s))
        return "".join(parts)

    @staticmethod
    def _object_html(transform: Any) -> str:
        """The relative model → object coordinates (1.5), when control points exist."""
        if transform is None:
            return ""
        head = "<h3>Object coordinates (1.5)</h3>"
        if not bool(transform):
            msg = str(_get(transform, "error_message") or "no transformation to object coordinates")
            return head + f'<p class="warn">{html.escape(msg)}</p>'
        n_control = len(_get(transform, "control_ids") or [])
        n_check = len(_get(transform, "check_ids") or [])
        text = (f"regular 3-D projectivity M̄ → M from {n_control} control points, "
                f"rms {format_number(_get(transform, 'rms_control'), significant=3)} at control")
        if n_check:
            text += f", {format_number(_get(transform, 'rms_check'), significant=3)} at {n_check} check points"
        return head + f"<p>{html.escape(text)} (object units)</p>"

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
    def _matrix_html(symbol: str, M: np.ndarray | None, caption: str) -> str:
        if M is None:
            return f"<p><span class='sym'>{symbol}</span>: –</p>"
        # Rounding noise (|v| below 1e-12 of the largest entry) prints as 0, not 4e-16.
        scale = float(np.max(np.abs(M[np.isfinite(M)]))) if np.any(np.isfinite(M)) else 0.0
        M = np.where(np.abs(M) < NOISE_FRACTION * scale, 0.0, M)
        # Preformatted rows: a copy gives one matrix row per line, columns aligned.
        cells = [[format_number(v, missing="–") for v in row] for row in M]
        width = max(len(c) for row in cells for c in row)
        text = "\n".join("  ".join(c.rjust(width) for c in row) for row in cells)
        return (f"<p><span class='sym'>{symbol}</span> <small>({html.escape(caption)})</small> =</p>"
                f"<pre style='margin-left:8px'>{html.escape(text)}</pre>")

    @staticmethod
    def _vector_text(value: Any, size: int, **kw: Any) -> str:
        if value is None:
            return "–"
        a = np.asarray(value, dtype=float).ravel()
        if a.size != size:
            return "–"
        if size == 1:
            return _html_number(a[0], **kw)
        return "(" + ", ".join(_html_number(v, **kw) for v in a) + ")"

    def _vector_rows_html(self, rows: Sequence[tuple[str, Any, int, str]]) -> str:
        # Values never wrap inside a number list; the caption column takes what is left.
        body = "".join(
            f"<tr><td style='white-space:nowrap'><span class='sym'>{sym}</span> = "
            f"{self._vector_text(val, size)}</td>"
            f"<td><small>{html.escape(caption)}</small></td></tr>"
            for sym, val, size, caption in rows)
        return f"<table cellspacing='0'>{body}</table>"

    def _epipoles_html(self, s: Any) -> str:
        rows = []
        for side, prime, key in (("left", "′", "left"), ("right", "″", "right")):
            w = _array(_get(s, f"epipole_{key}"), (3,))
            affine = _get(s, f"epipole_{key}_affine")
            pixel = _get(s, f"epipole_{key}_pixel")
            if w is not None:
                at_inf = is_at_infinity(w)
            else:
                at_inf = affine is None and pixel is None
            if at_inf:
                direction = ""
                if w is not None and float(np.hypot(w[1], w[2])) > 0:
                    d = w[1:] / np.hypot(w[1], w[2])
                    direction = f" (direction u₁ : u₂ = {_html_number(d[0], significant=4)} : " \
                                f"{_html_number(d[1], significant=4)})"
                text = f"at infinity{direction}"
            else:
                text = f"u = {self._vector_text(affine, 2)} <small>affine</small>"
                if pixel is not None:
                    text += f"<br>x = {self._vector_text(pixel, 2, decimals=1)}"
                    text += self._epipole_sigma_text(s, key) + " <small>px</small>"
            rows.append(f"<tr><td style='white-space:nowrap'><span class='sym'>w{prime}</span> "
                        f"<small>({side})</small></td><td style='white-space:nowrap'>{text}</td></tr>")
        return f"<table cellspacing='0'>{''.join(rows)}</table>"

    @staticmethod
    def _epipole_sigma_text(s: Any, side: str) -> str:
        """`` ± (σx, σy)`` of the pixel epipole (first-order, from the covariance of F), or ``""``."""
        uncertainty = getattr(s, "epipole_uncertainty", None)
        found = uncertainty(side) if callable(uncertainty) else None
        if found is None:
            return ""
        sx, sy = (math.sqrt(max(float(v), 0.0)) for v in np.diag(np.asarray(found[1], dtype=float)))
        if not (math.isfinite(sx) and math.isfinite(sy)):
            return ""
        return f" ± ({_html_number(sx, significant=2)}, {_html_number(sy, significant=2)})"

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
        rows.append(("σ₈/σ₁", _html_number(_get(s, "conditioning", "diagnosis.conditioning"), significant=3),
                     "conditioning of the normalised design matrix (< 10⁻³ weak, < 10⁻⁹ critical)"))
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
