"""The paper's section 4 (items a–i) for one solution, as the quantities the results panel shows.

:func:`section4_steps` arranges what a :class:`~apdesk.core.stereo.StereoSolution` holds — and what
:mod:`apdesk.project.section4` derives from it (M̄ → M in the paper's normalisation, A′, A″, u_N,
the display table) — into the paper's order: one :class:`Step` per item, each a list of
:class:`Quantity` (a number, a vector, a matrix or a table) labelled from
:data:`apdesk.project.labels.LABELS`, the one table of symbols and equation numbers that the report
and the CLI use too. Both normal cases are given: 3.2 (items f–h, via the relative orientation) and
3.3 (item i, directly from Z), each from :func:`apdesk.core.normal_case.normal_case_of_pair`, the
normal case the solve and the export use.

Below eight points (no correlation yet) :func:`early_steps` gives what can already be computed:
A_v′, A_v″ (1.4.1) of each image whose G0, G1, G2 are measured, and u′, u″ of its points.

Numbers are kept as floats; how many digits are shown is the panel's choice
(:func:`format_value`: six significant, the paper's printed decimals, or full precision). Nothing
here imports Qt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from apdesk.core.affine import image_affine_transform, object_affine_from_cartesian
from apdesk.core.normal_case import NORMAL_CASE_METHODS, normal_case_of_pair, normal_plane_projectivity
from apdesk.core.normal_case import output_affine_transform, reconstruct_from_normal_case
from apdesk.project.labels import ITEMS, LABELS, Label
from apdesk.project.section4 import fifth_point_from_settings, model_to_object_affine, normal_case_figures

__all__ = ["Quantity", "DeferredTable", "Step", "PRECISIONS", "DEFAULT_PRECISION", "MAX_TABLE_ROWS", "format_number", "format_value",
           "section4_steps", "early_steps", "normal_cases_of"]

#: The precision switch: six significant digits, the digits the paper prints, or all (shortest round trip).
PRECISIONS = {"six": "6 significant digits", "paper": "the paper's digits", "full": "full precision"}
DEFAULT_PRECISION = "six"
#: Longer tables show their first rows only (the report prints them all).
MAX_TABLE_ROWS = 400
#: Entries below this fraction of a matrix' largest one are rounding noise (shown as 0).
NOISE_FRACTION = 1e-12


@dataclass
class Quantity:
    """One quantity of a step: what it is (``label``) and its numbers.

    Attributes
    ----------
    key : str
        A key of :data:`~apdesk.project.labels.LABELS` (several quantities may share one, e.g. T′ of 3.2
        and of 3.3; ``method`` tells them apart).
    kind : {"scalar", "vector", "matrix", "table", "text"}
    value : float, ndarray (k,), ndarray (r, c), ndarray (rows, columns) or str
    decimals : int
        The decimals the paper prints for it (the "paper digits" precision).
    columns : list of str
        Column headings of a table.
    rows : list of str
        Row names of a table (point ids).
    method : str
        ``"3.2"`` or ``"3.3"`` for the normal-case quantities, else ``""``.
    note : str
        One line shown under the quantity (e.g. what a check shows).
    symbol : str
        Overrides the label's symbol (text) where the quantity is one component of a labelled whole.
    name : str
        Overrides the label's name where the quantity is derived from the labelled one (its pixel form,
        its singular values).
    """

    key: str
    kind: str
    value: Any
    decimals: int = 7
    columns: list[str] = field(default_factory=list)
    rows: list[str] = field(default_factory=list)
    method: str = ""
    note: str = ""
    symbol: str = ""
    name: str = ""

    @property
    def label(self) -> Label:
        return LABELS[self.key]

    @property
    def anchor(self) -> str:
        """A name unique within the steps (the open/closed state of the panel is kept by it)."""
        return f"{self.key}@{self.method}" if self.method else self.key

    @property
    def opens(self) -> bool:
        """Matrices and tables are opened on request; numbers and vectors are shown in their line."""
        return self.kind in ("matrix", "table")


class DeferredTable(Quantity):
    """A per-point table whose rows are computed when first read (the panel opens it, or a caller asks).

    The normal-case tables (u_N of 3.2 and 3.3, the display table, the model from the normal case) cost a
    solve of thousands of points more than the solve itself; closed, as they are by default, they cost
    nothing. ``build()`` returns ``(values (rows, columns), row ids, note or None)``; a build that fails
    gives an empty table whose note says why.

    Attributes
    ----------
    built : bool
        The rows have been computed.
    """

    def __init__(self, key: str, build: Callable[[], tuple[np.ndarray, list[str], str | None]], decimals: int,
                 columns: Sequence[str], method: str = "", note: str = "", symbol: str = "", name: str = "") -> None:
        self.key, self.kind, self.decimals, self.columns = key, "table", decimals, list(columns)
        self.method, self.symbol, self.name = method, symbol, name
        self._note = note
        self._build = build
        self._table: tuple[np.ndarray, list[str], str] | None = None

    @property
    def built(self) -> bool:
        return self._table is not None

    def _rows_now(self) -> tuple[np.ndarray, list[str], str]:
        if self._table is None:
            try:
                values, rows, note = self._build()
            except (ValueError, np.linalg.LinAlgError) as exc:
                values, rows, note = np.zeros((0, len(self.columns))), [], f"could not be computed: {exc}"
            self._table = (np.asarray(values, dtype=float).reshape(len(rows), -1), list(rows),
                           self._note if note is None else note)
        return self._table

    @property
    def value(self) -> np.ndarray:  # type: ignore[override]
        return self._rows_now()[0]

    @property
    def rows(self) -> list[str]:  # type: ignore[override]
        return self._rows_now()[1]

    @property
    def note(self) -> str:  # type: ignore[override]
        """Said under the caption: the given note until built, then the build's (it may name a figure)."""
        return self._table[2] if self._table is not None else self._note


def _memo(compute: Callable[[], Any]) -> Callable[[], Any]:
    """``compute`` run once, on the first call (its result, or its exception, kept)."""
    box: list = []

    def once() -> Any:
        if not box:
            try:
                box.append((compute(), None))
            except (ValueError, np.linalg.LinAlgError) as exc:
                box.append((None, exc))
        value, exc = box[0]
        if exc is not None:
            raise exc
        return value

    return once


@dataclass
class Step:
    """One item (``"a"``..``"i"``) of section 4 with its quantities; ``missing`` says why one is empty."""

    item: str
    quantities: list[Quantity] = field(default_factory=list)
    missing: str = ""

    @property
    def title(self) -> str:
        return ITEMS[self.item]


# ----------------------------------------------------------------------------------------------
# formatting
# ----------------------------------------------------------------------------------------------
def format_number(value: Any, decimals: int | None = None, significant: int = 6, missing: str = "",
                  exact: bool = False) -> str:
    """The one number formatter of the GUI: refuses non-finite numbers.

    Parameters
    ----------
    value : number or None
    decimals : int, optional
        Fixed decimals (e.g. 2 for pixels). Default: ``significant`` significant digits.
    significant : int
    missing : str
        Returned for ``None``, non-numbers, NaN and ±inf (never "nan").
    exact : bool
        Every digit: the shortest text that reads back as the same float (``repr``).
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        return missing
    if not math.isfinite(v):
        return missing
    if exact:
        text = repr(v)
    elif decimals is not None:
        text = f"{v:.{decimals}f}"
    else:
        text = f"{v:.{significant}g}"  # "1.23457e-07": copies into Python or a spreadsheet as is
    if text.startswith("-") and float(text) == 0:
        text = text[1:]  # no "-0.00"
    return text


def format_value(value: Any, precision: str = DEFAULT_PRECISION, decimals: int = 7, missing: str = "–") -> str:
    """One number as the precision switch says (:func:`format_number`; ``missing`` for None, NaN and ±inf).

    ``"six"``: six significant digits (``%.6g``); ``"paper"``: ``decimals`` fixed decimals (the paper's);
    ``"full"``: the shortest text that reads back as the same float (``repr``).
    """
    return format_number(value, decimals=decimals if precision == "paper" else None, missing=missing,
                         exact=precision == "full")


def denoised(M: np.ndarray) -> np.ndarray:
    """``M`` with entries below :data:`NOISE_FRACTION` of its largest one set to 0 (rounding noise)."""
    M = np.asarray(M, dtype=float)
    finite = M[np.isfinite(M)]
    scale = float(np.max(np.abs(finite))) if finite.size else 0.0
    return np.where(np.abs(M) < NOISE_FRACTION * scale, 0.0, M)


# ----------------------------------------------------------------------------------------------
# the steps
# ----------------------------------------------------------------------------------------------
def _array(value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray | None:
    if value is None:
        return None
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if shape is not None:
        if a.size != int(np.prod(shape)):
            return None
        a = a.reshape(shape)
    return a if np.all(np.isfinite(a)) else None


def _basic_pixels(solution: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """Measured pixels of G0..G3 (4, 2) in both images, from the solution's affine frames."""
    roles = list(solution.roles)
    try:
        index = [roles.index(r) for r in ("G0", "G1", "G2", "G3")]
    except ValueError:
        return None
    out = []
    for A_v, u in ((solution.A_v_left, solution.u_left), (solution.A_v_right, solution.u_right)):
        if A_v is None or u is None:
            return None
        uu = np.asarray(u, dtype=float)[index]
        xy = (np.column_stack([np.ones(4), uu]) @ np.asarray(A_v, dtype=float).T)[:, 1:]
        if not np.all(np.isfinite(xy)):
            return None
        out.append(xy)
    return out[0], out[1]


def normal_cases_of(solution: Any) -> dict[str, Any]:
    """The normal case of both methods (``{"3.2": NormalCase, "3.3": NormalCase}``; either may test false).

    The solution's own one (its method) is taken as it is; the other is
    :func:`~apdesk.core.normal_case.normal_case_of_pair` of the same F, basic points and y_A.
    """
    own = getattr(solution, "normal_case", None)
    out: dict[str, Any] = {}
    basic = _basic_pixels(solution)
    for method in NORMAL_CASE_METHODS:
        if own is not None and getattr(own, "method", "") == method:
            out[method] = own
        elif basic is not None and solution.F is not None:
            out[method] = normal_case_of_pair(solution.F, basic[0], basic[1], method=method,
                                              axis_point=solution.axis_point)
    return out


def _point_rows(ids: Sequence[str], values: np.ndarray) -> tuple[list[str], np.ndarray]:
    """The rows of ``values`` (N, k) that are finite throughout, with their ids."""
    values = np.asarray(values, dtype=float).reshape(len(ids), -1)
    finite = np.isfinite(values).all(axis=1)
    if finite.all():
        return [str(pid) for pid in ids], values
    keep = np.flatnonzero(finite)
    return [str(ids[k]) for k in keep.tolist()], values[keep]


def _item_a(solution: Any, object_xyz: dict[str, Any]) -> Step:
    step = Step("a")
    roles = dict(zip(solution.roles, solution.ids))
    basic_ids = [roles.get(r) for r in ("G0", "G1", "G2", "G3")]
    if not object_xyz or any(b not in object_xyz for b in basic_ids):
        step.missing = ("needs the object coordinates (X, Y, Z) of G0..G3 (control points); "
                        "the relative model of item e does not")
        return step
    ids = [pid for pid in solution.ids if pid in object_xyz]
    X = np.array([object_xyz[pid] for pid in ids], dtype=float)
    basic = np.array([object_xyz[b] for b in basic_ids], dtype=float)
    try:
        y = object_affine_from_cartesian(X, basic)
    except ValueError as exc:
        step.missing = f"the object coordinates of G0..G3 span no affine system: {exc}"
        return step
    rows, y = _point_rows(ids, y)
    step.quantities.append(Quantity("object_affine", "table", y, 7, ["y1", "y2", "y3"], rows))
    return step


def _affine_table(solution: Any) -> Quantity | None:
    if solution.u_left is None or solution.u_right is None:
        return None
    both = np.column_stack([np.asarray(solution.u_left, float), np.asarray(solution.u_right, float)])
    rows, values = _point_rows(solution.ids, both)
    return Quantity("u_left", "table", values, 7, ["u′1", "u′2", "u″1", "u″2"], rows,
                    symbol="u′, u″")


def _item_b(solution: Any) -> Step:
    step = Step("b")
    for key, A_v in (("A_v_left", solution.A_v_left), ("A_v_right", solution.A_v_right)):
        A = _array(A_v, (3, 3))
        if A is not None:
            step.quantities.append(Quantity(key, "matrix", A, 3))
    table = _affine_table(solution)
    if table is not None:
        step.quantities.append(table)
    return step


def _item_c(solution: Any) -> Step:
    step = Step("c")
    Z = _array(solution.Z, (3, 3))
    if Z is None:
        step.missing = "no correlation"
        return step
    step.quantities.append(Quantity("Z", "matrix", denoised(Z), 8))
    step.quantities.append(Quantity("det_Z", "scalar", float(np.linalg.det(Z)), 10))
    singular = np.linalg.svd(Z, compute_uv=False)
    step.quantities.append(Quantity("Z", "vector", singular, 8, symbol="σ(Z)", method="svd",
                                    name="singular values of Z (SVD): the third is 0 for a correlation of rank 2"))
    for key, affine, homogeneous in (("epipole_left", solution.epipole_left_affine, solution.epipole_left),
                                     ("epipole_right", solution.epipole_right_affine, solution.epipole_right)):
        a = _array(affine, (2,))
        if a is not None:
            step.quantities.append(Quantity(key, "vector", a, 5))
            side = key.split("_")[1]
            pixel = _array(getattr(solution, f"{key}_pixel", None), (2,))
            if pixel is not None:
                step.quantities.append(Quantity(key, "vector", pixel, 1, method="px", symbol=f"{LABELS[key].text} [px]",
                                                name="the same epipole in pixels",
                                                note=_epipole_sigma_note(solution, side)))
        else:
            w = _array(homogeneous, (3,))
            direction = "" if w is None or not np.hypot(w[1], w[2]) > 0 else \
                f"direction u1 : u2 = {w[1] / np.hypot(w[1], w[2]):.4f} : {w[2] / np.hypot(w[1], w[2]):.4f}"
            step.quantities.append(Quantity(key, "text", "at infinity" + (f" ({direction})" if direction else ""), 5))
    F = _array(solution.F, (3, 3))
    if F is not None:
        step.quantities.append(Quantity("F", "matrix", denoised(F), 10))
    return step


def _epipole_sigma_note(solution: Any, side: str) -> str:
    """``"± (σx, σy) px (1 σ, from the covariance of F)"`` of a pixel epipole, or ``""``."""
    uncertainty = getattr(solution, "epipole_uncertainty", None)
    found = uncertainty(side) if callable(uncertainty) else None
    if found is None:
        return ""
    sx, sy = (math.sqrt(max(float(v), 0.0)) for v in np.diag(np.asarray(found[1], dtype=float)))
    if not (math.isfinite(sx) and math.isfinite(sy)):
        return ""
    return f"± ({sx:.2g}, {sy:.2g}) px (1 σ, from the covariance of F)"


def _item_d(solution: Any) -> Step:
    step = Step("d")
    ro = solution.relative_orientation
    yA = _array(solution.axis_point, (3,))
    if yA is not None:
        step.quantities.append(Quantity("axis_point", "vector", yA, 1,
                                        note="chosen by apdesk" if solution.axis_point_chosen else "from the settings"))
    if ro is None:
        step.missing = "no relative orientation"
        return step
    for key, value in (("mu_left", ro.mu_left), ("centre_left", getattr(ro, "centre_left", None)),
                       ("mu_right", ro.mu_right), ("centre_right", getattr(ro, "centre_right", None))):
        a = _array(value, (3,))
        if a is not None:
            step.quantities.append(Quantity(key, "vector", a, 7))
        elif key.startswith("centre"):
            step.quantities.append(Quantity(key, "text", "at infinity", 7))
    return step


def _item_e(solution: Any, settings: dict[str, Any]) -> Step:
    step = Step("e")
    if solution.model_y is None:
        step.missing = "no relative model"
        return step
    y_bar = np.asarray(solution.model_y, dtype=float)
    values = np.column_stack([y_bar, np.asarray(solution.model_residual, dtype=float).reshape(-1, 1)]) \
        if solution.model_residual is not None else y_bar
    rows, values = _point_rows(solution.model_ids, values)
    columns = ["ȳ1", "ȳ2", "ȳ3"] + (["r"] if values.shape[1] == 4 else [])
    step.quantities.append(Quantity("model", "table", values, 7, columns, rows))
    affine = model_to_object_affine(solution, fifth_point_from_settings(settings))
    transform = solution.object_transform
    if affine is not None:
        ids = [pid for pid in solution.model_ids if pid in affine.y]
        y = np.array([affine.y[pid] for pid in ids], dtype=float).reshape(-1, 3)
        rows, y = _point_rows(ids, y)
        step.quantities.append(Quantity("object_affine", "table", y, 7, ["y1", "y2", "y3"], rows, method="e",
                                        symbol="M̄ → M: y"))
        note = f"scaled so that point {affine.fifth} has weight 1" if affine.fifth else ""
        step.quantities.append(Quantity("model_to_object_affine", "matrix", denoised(affine.M), 9, note=note))
    elif transform is None:
        step.missing = "M̄ → M and object coordinates need five or more control points (X, Y, Z)"
    if transform is not None and bool(transform):
        ids = [pid for pid in solution.model_ids if pid in transform.object_xyz]
        X = np.array([transform.object_xyz[pid] for pid in ids], dtype=float).reshape(-1, 3)
        rows, X = _point_rows(ids, X)
        n_control, n_check = len(transform.control_ids), len(transform.check_ids)
        note = (f"{transform.method} from {n_control} control points, rms {format_value(transform.rms_control)} at "
                f"control" + (f", {format_value(transform.rms_check)} at {n_check} check points" if n_check else ""))
        step.quantities.append(Quantity("object", "table", X, 3, ["X", "Y", "Z"], rows, note=note))
    elif transform is not None:
        step.missing = str(getattr(transform, "error_message", "") or "no transformation to object coordinates")
    return step


def _normal_case_failed(step: Step, nc: Any, method: str) -> bool:
    if nc is None:
        step.missing = f"the normal case {method} needs the correlation and G0..G3"
        return True
    if not bool(nc):
        step.missing = f"normal case {method}: {getattr(nc, 'error_message', '') or 'not possible'}"
        return True
    return False


def _uN_table(figures: Callable[[], Any], method: str, decimals: int) -> DeferredTable:
    """u_N of the paired points (3.3.1, 3.1.3), computed when the table is first read."""
    def build() -> tuple[np.ndarray, list[str], None]:
        f = figures()
        values = np.column_stack([f.uN_left, f.uN_right])[f.finite]
        return values, [pid for pid, ok in zip(f.ids, f.finite) if ok], None

    return DeferredTable("u_N", build, decimals, ["u′N1", "u′N2", "u″N1", "u″N2"], method=method)


def _figures_of(solution: Any, nc: Any) -> Callable[[], Any]:
    """:func:`~apdesk.project.section4.normal_case_figures` of ``nc``, computed once, when first needed."""
    return _memo(lambda: normal_case_figures(solution, nc))


def _model_from_normal_case(solution: Any, model: Any, uN: DeferredTable) -> DeferredTable:
    """Item h: the relative model reconstructed from the normal-case images, against item e's."""
    def build() -> tuple[np.ndarray, list[str], str]:
        y_normal, _ = reconstruct_from_normal_case(model, uN.value[:, :2], uN.value[:, 2:])
        index = {pid: k for k, pid in enumerate(solution.model_ids)}
        shown = [k for k, pid in enumerate(uN.rows) if pid in index]
        rows = [uN.rows[k] for k in shown]
        y_normal = np.asarray(y_normal, dtype=float).reshape(-1, 3)[shown]
        direct = np.asarray(solution.model_y, dtype=float)[[index[p] for p in rows]]
        rows_ok, y_show = _point_rows(rows, y_normal)
        difference = float(np.max(np.abs(y_normal - direct))) if len(rows) else 0.0
        return y_show, rows_ok, (f"largest difference from the direct model of item e: "
                                 f"{format_value(difference, 'six')}")

    return DeferredTable("model_normal_case", build, 7, ["ȳ1", "ȳ2", "ȳ3"], method="3.2",
                         note="the reconstruction from the normal-case images (computed when opened)")


def _items_f_g_h(solution: Any, nc: Any) -> list[Step]:
    f, g, h = Step("f"), Step("g"), Step("h")
    if _normal_case_failed(f, nc, "3.2"):
        g.missing = h.missing = f.missing
        return [f, g, h]
    m = "3.2"
    for key, value in (("uN3_left", nc.uN3_left), ("mu_N_left", nc.mu_N), ("w_left", nc.w_left)):
        a = _array(value)
        if a is not None:
            f.quantities.append(Quantity(key, "vector", a, 7, method=m))
    f.quantities.append(Quantity("z_N_32", "scalar", nc.z_N, 7, method=m))
    for key, value in (("uN3_right", nc.uN3_right), ("mu_N_right", nc.mu_N_right)):
        a = _array(value)
        if a is not None:
            f.quantities.append(Quantity(key, "vector", a, 7, method=m))
    for key, value in (("centre_left", nc.centre_left), ("centre_right", nc.centre_right)):
        a = _array(value, (3,))
        if a is not None:
            f.quantities.append(Quantity(key, "vector", a, 7, method=m,
                                         note="the centre of the relative orientation: the normal-case bundle keeps it"))
    g.quantities.append(Quantity("T_left", "matrix", denoised(nc.T_left), 7, method=m))
    g.quantities.append(Quantity("T_right", "matrix", denoised(nc.T_right), 7, method=m))
    uN = _uN_table(_figures_of(solution, nc), m, 8)
    g.quantities.append(uN)
    ZN = _array(nc.Z_N, (3, 3))
    if ZN is not None:
        g.quantities.append(Quantity("Z_N", "matrix", denoised(ZN), 7, method=m))
    # item h: the relative model from the normal-case images is the direct one (item e)
    model = getattr(nc, "model", None)
    if model is None or not bool(model) or solution.model_y is None:
        h.missing = "needs the normal-case bundles (y_A) and the relative model"
        return [f, g, h]
    h.quantities.append(_model_from_normal_case(solution, model, uN))
    return [f, g, h]


def _display_table(figures: Callable[[], Any], uN: DeferredTable) -> DeferredTable:
    """The display table of 3.4 (E44): X′, X″ and the parallax d of the points with a u_N."""
    def build() -> tuple[np.ndarray, list[str], str]:
        t = figures().table
        return (np.column_stack([t.X_left, t.X_right, t.parallax]), uN.rows,
                f"X″2 shifted by {t.shift:.2f} (zero mean parallax)")

    return DeferredTable("display", build, 1, ["X′1", "X′2", "X″1", "X″2", "d"], method="3.3",
                         note="X″2 shifted to zero mean parallax")


def _item_i(solution: Any, nc: Any, other: Any) -> Step:
    step = Step("i")
    if _normal_case_failed(step, nc, "3.3"):
        return step
    m = "3.3"
    step.quantities.append(Quantity("z_N", "scalar", nc.z_N, 8, method=m))
    tau = np.r_[np.asarray(nc.tau_left, float), np.asarray(nc.tau_right, float)]
    step.quantities.append(Quantity("tau_33", "vector", tau, 8, method=m, symbol="τ′1, τ′2, τ″1, τ″2"))
    step.quantities.append(Quantity("T_left", "matrix", denoised(nc.T_left), 8, method=m))
    step.quantities.append(Quantity("T_right", "matrix", denoised(nc.T_right), 8, method=m))
    model = getattr(nc, "model", None)
    if model is not None and bool(model):
        for key, mu, centre in (("mu_N_left", model.mu_left, model.centre_left),
                                ("mu_N_right", model.mu_right, model.centre_right)):
            a = _array(mu, (3,))
            if a is not None:
                step.quantities.append(Quantity(key, "vector", a, 7, method=m))
            c = _array(centre, (3,))
            side = "centre_left" if key == "mu_N_left" else "centre_right"
            step.quantities.append(Quantity(side, "vector", c, 7, method=m) if c is not None
                                   else Quantity(side, "text", "at infinity", 7, method=m))
    figures = _figures_of(solution, nc)
    uN = _uN_table(figures, m, 6)
    step.quantities.append(uN)
    for key, tau_side in (("A_left", nc.tau_left), ("A_right", nc.tau_right)):
        try:  # A′, A″ (3.4.1), as normal_case_figures computes them
            A = _array(output_affine_transform(nc.z_N, tau_side), (3, 3))
        except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
            A = None
        if A is not None:
            step.quantities.append(Quantity(key, "matrix", denoised(A), 6, method=m))
    step.quantities.append(_display_table(figures, uN))
    if other is not None and bool(other):
        step.quantities.append(_side_by_side(other, nc))
        try:
            H, mismatch = normal_plane_projectivity(other, nc)
        except (ValueError, np.linalg.LinAlgError):
            H = None
        if H is not None and np.all(np.isfinite(H)):
            step.quantities.append(Quantity("normal_plane_projectivity", "matrix", denoised(H), 8, method=m,
                                            note=f"T(3.3) = H T(3.2) in both images, mismatch "
                                                 f"{format_value(mismatch, 'six')}"))
    return step


def _side_by_side(first: Any, second: Any) -> Quantity:
    """3.2 and 3.3 in two columns: z_N, τ′1, τ′2, τ″1, τ″2 and the decomposition residual."""
    rows = ["z_N", "τ′1", "τ′2", "τ″1", "τ″2", "residual"]
    columns = []
    for nc in (first, second):
        columns.append([nc.z_N, *np.asarray(nc.tau_left, float), *np.asarray(nc.tau_right, float), nc.residual])
    return Quantity("T_33", "table", np.array(columns, dtype=float).T, 8, ["3.2", "3.3"], rows, method="both",
                    symbol="3.2 | 3.3", note="the two normal cases side by side (each one normal case of the pair; "
                                             "they differ by one plane projectivity H, E32)")


def section4_steps(solution: Any, object_xyz: dict[str, Any] | None = None,
                   settings: dict[str, Any] | None = None,
                   normal_cases: Callable[[Any], dict[str, Any]] = normal_cases_of) -> list[Step]:
    """Items a–i of section 4 for a solved pair, in the paper's order.

    Parameters
    ----------
    solution : StereoSolution
        A successful solve (``bool(solution)``); what a stage could not give leaves its step's
        ``missing`` set.
    object_xyz : dict id -> (X, Y, Z), optional
        Known object coordinates of the points (item a).
    settings : dict, optional
        The project's settings (``fifth_point`` for M̄ → M, item e).
    """
    settings = settings or {}
    cases = normal_cases(solution)
    steps = [_item_a(solution, object_xyz or {}), _item_b(solution), _item_c(solution), _item_d(solution),
             _item_e(solution, settings)]
    steps += _items_f_g_h(solution, cases.get("3.2"))
    steps.append(_item_i(solution, cases.get("3.3"), cases.get("3.2")))
    return steps


def early_steps(ids: Sequence[str], roles: Sequence[str | None], left: Sequence[Any],
                right: Sequence[Any]) -> list[Step]:
    """What can be computed before the correlation: item b's A_v′, A_v″ and u′, u″ (1.4.1).

    Parameters
    ----------
    ids, roles : sequences (N,)
    left, right : sequences (N,) of (x, y) or None
        Measured pixels (None where not measured).

    Each image whose G0, G1, G2 are measured gets its A_v and the affine coordinates of its points.
    """
    step = Step("b")
    table_columns: list[str] = []
    columns: list[np.ndarray] = []
    for side, key, mark, xy in (("left", "A_v_left", "′", left), ("right", "A_v_right", "″", right)):
        frame = []
        for role in ("G0", "G1", "G2"):
            k = next((i for i, r in enumerate(roles) if r == role), None)
            frame.append(None if k is None else xy[k])
        if any(f is None for f in frame):
            continue
        try:
            A_v = image_affine_transform(*frame)
        except ValueError:
            continue
        step.quantities.append(Quantity(key, "matrix", A_v, 3))
        pix = np.array([(np.nan, np.nan) if p is None else p for p in xy], dtype=float).reshape(-1, 2)
        u = np.linalg.solve(A_v, np.column_stack([np.ones(len(pix)), pix]).T).T
        columns.append(u[:, 1:] / u[:, :1])
        table_columns += [f"u{mark}1", f"u{mark}2"]
    if not step.quantities:
        step.missing = "A_v′, A_v″ need G0, G1 and G2 measured in an image"
        return [step]
    values = np.column_stack(columns)
    keep = [k for k in range(len(ids)) if np.any(np.isfinite(values[k]))]
    step.quantities.append(Quantity("u_left", "table", values[keep], 7, table_columns, [str(ids[k]) for k in keep],
                                    symbol="u′, u″" if len(columns) == 2 else ("u′" if "u′1" in table_columns else "u″")))
    return [step]
