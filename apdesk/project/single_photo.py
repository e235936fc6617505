"""The single-photograph model: one photograph of the project, its camera, its control points, its orientation.

Qt-free. :class:`SinglePhotoState` is an immutable value (side, camera, control points) with pure edits
(``with_point``, ``renamed``, ``with_camera`` ...); :class:`SinglePhotoModel` holds the current state of one
project, keeps it in the project's ``"single_photo"`` section and tells its views when it changed. The undo
commands (:mod:`apdesk.commands.single_photo`) swap states of the model; the window
(:mod:`apdesk.qt.single_photo`) only shows the model.

The section in the project file (key :data:`SINGLE_PHOTO_SECTION`, see :mod:`apdesk.io.project_file`)::

    {"side": "left", "focal_mm": 152.0, "pixel_size_mm": 0.012, "principal_point_px": [459.5, 459.5],
     "points": [{"id": "P0", "xy": [101.5, 220.0], "xyz": [1000.0, 2000.0, 310.0]},
                {"id": "C2", "xy": [50.0, 60.0], "xyz": null}]}

:meth:`SinglePhotoState.from_section` reads it (typed and checked), :meth:`SinglePhotoState.to_section` writes it
back key for key. Opening a project writes nothing: a file loads unchanged and saves identically until an edit.

Conventions (:mod:`apdesk.core.conventions`): pixels x right, y down; film x right, y up, origin at the
principal point, mm: ``x_film = (x - px) s``, ``y_film = -(y - py) s``; object right-handed, Z up;
``M = R3(kappa) R2(phi) R1(omega)`` object -> image; ``x = -f m1.(X-XL)/m3.(X-XL)`` (paper 1.6).
"""

from __future__ import annotations

import math
import re
import textwrap
from functools import lru_cache
from dataclasses import dataclass, field, replace
from typing import Any, Iterable, Sequence

import numpy as np

from apdesk.core.conventions import film_from_pixels, pixel_line_from_film_line, pixel_offsets_from_film
from apdesk.core.fiducials import FIDUCIAL_MODELS, MIN_FIDUCIALS, FiducialFit, fit_fiducials
from apdesk.core.projectivity import line_segment_in_rectangle
from apdesk.core.resection import PhotographOrientation, orient_photograph, plane_mask, scheimpflug_line_on_plane
from apdesk.errors import ApdeskError
from apdesk.project.model import SIDES, Project, Signal

__all__ = ["SINGLE_PHOTO_SECTION", "INTERIOR_MODES", "ControlPoint", "Fiducial", "SinglePhotoError", "SinglePhotoState", "SinglePhotoModel",
           "ResidualDrawing", "control_points_of_project", "orientation_report", "note_quantities_lines", "interior_orientation_lines", "pixel_offsets_of_state",
           "pixel_size_of_state", "residuals_by_id",
           "residual_drawing", "vanishing_line_in_view", "nice_factor"]

#: Key of the single-photograph section in the project file (``Project.extra_sections``).
SINGLE_PHOTO_SECTION = "single_photo"
#: Camera of a new single-photograph state: a 152 mm aerial camera scanned at 12 µm.
DEFAULT_FOCAL_MM = 152.0
DEFAULT_PIXEL_SIZE_MM = 0.012
_NUMBERED = re.compile(r"^C(\d+)$")
_FIDUCIAL_NUMBERED = re.compile(r"^F(\d+)$")
#: How pixels become film coordinates: a pixel size and principal point, or a fit to the fiducial marks.
INTERIOR_MODES = ("pixel", *FIDUCIAL_MODELS)
#: The longest residual vector is drawn about this fraction of the image diagonal.
VECTOR_FRACTION = 0.06
#: Residuals below this (px) are rounding noise of exact data: no vectors are drawn.
NEGLIGIBLE_RESIDUAL_PX = 1e-4


class SinglePhotoError(ApdeskError, ValueError):
    """An edit the single-photograph state cannot take (empty or duplicate id, unknown point, bad number)."""


def _finite(values: Iterable[float], what: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise SinglePhotoError("bad_number", f"{what}: not numbers") from None
    if not all(math.isfinite(v) for v in out):
        raise SinglePhotoError("bad_number", f"{what}: must be finite numbers, got {out}")
    return out


@dataclass(frozen=True)
class ControlPoint:
    """One control point: its pixel position in the photograph and its object coordinates (or ``None`` yet).

    Parameters
    ----------
    id : str
        Non-empty label, unique in the state.
    xy : (float, float)
        Pixel coordinates (x right, y down) [px].
    xyz : (float, float, float) or None
        Object coordinates X, Y, Z; ``None`` while not typed (the point is then not used).
    """

    id: str
    xy: tuple[float, float]
    xyz: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", str(self.id))
        xy = _finite(self.xy, f"point {self.id}: x, y")
        if len(xy) != 2:
            raise SinglePhotoError("bad_number", f"point {self.id}: x, y must be two numbers")
        object.__setattr__(self, "xy", xy)
        if self.xyz is not None:
            xyz = _finite(self.xyz, f"point {self.id}: X, Y, Z")
            if len(xyz) != 3:
                raise SinglePhotoError("bad_number", f"point {self.id}: X, Y, Z must be three numbers")
            object.__setattr__(self, "xyz", xyz)


@dataclass(frozen=True)
class Fiducial:
    """One fiducial mark: where it was measured on the scan and its calibrated film coordinates (either may be missing).

    Parameters
    ----------
    id : str
        Non-empty label, unique among the fiducials (``F1`` ... as on the calibration certificate).
    xy : (float, float) or None
        Scanner pixel coordinates (x right, y down) [px]; ``None`` while not measured.
    film : (float, float) or None
        Calibrated film coordinates (x right, y up) [mm]; ``None`` while not typed.
    """

    id: str
    xy: tuple[float, float] | None = None
    film: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", str(self.id))
        for name in ("xy", "film"):
            value = getattr(self, name)
            if value is not None:
                pair = _finite(value, f"fiducial {self.id}: {name}")
                if len(pair) != 2:
                    raise SinglePhotoError("bad_number", f"fiducial {self.id}: {name} must be two numbers")
                object.__setattr__(self, name, pair)

    @property
    def complete(self) -> bool:
        return self.xy is not None and self.film is not None


@dataclass(frozen=True)
class SinglePhotoState:
    """Side, camera and control points of the single-photograph tool; every edit returns a new state.

    Attributes
    ----------
    side : {"left", "right"}
        Which photograph of the project.
    focal_mm, pixel_size_mm : float
        f [mm] and the size of one pixel on the film [mm / px], both positive.
    principal_point_px : (float, float)
        Principal point in pixels.
    points : tuple of ControlPoint
        In measuring order.
    fiducials : tuple of Fiducial
        The fiducial marks of a scanned photograph.
    interior : {"pixel", "affine", "projective"}
        Film coordinates from ``pixel_size_mm`` and ``principal_point_px`` ("pixel"), or from the affine /
        projective map fitted to the fiducials minus ``principal_point_film_mm``
        (:mod:`apdesk.core.fiducials`).
    principal_point_film_mm : (float, float)
        The principal point in the calibrated fiducial system (the certificate's x0, y0) [mm].
    plane_points : tuple of str
        Control points marked as the plane of the 8-parameter step; empty: the robust best-fit plane.
    """

    side: str = "left"
    focal_mm: float = DEFAULT_FOCAL_MM
    pixel_size_mm: float = DEFAULT_PIXEL_SIZE_MM
    principal_point_px: tuple[float, float] = (0.0, 0.0)
    points: tuple[ControlPoint, ...] = field(default=())
    fiducials: tuple[Fiducial, ...] = field(default=())
    interior: str = "pixel"
    principal_point_film_mm: tuple[float, float] = (0.0, 0.0)
    plane_points: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise SinglePhotoError("bad_side", f"the photograph is 'left' or 'right', got {self.side!r}")
        focal, pixel = _finite((self.focal_mm, self.pixel_size_mm), "focal length and pixel size")
        object.__setattr__(self, "focal_mm", focal)
        object.__setattr__(self, "pixel_size_mm", pixel)
        pp = _finite(self.principal_point_px, "principal point")
        if len(pp) != 2:
            raise SinglePhotoError("bad_number", "the principal point is two numbers (pixels)")
        object.__setattr__(self, "principal_point_px", pp)
        points = tuple(self.points)
        ids = [p.id for p in points]
        if len(set(ids)) != len(ids):
            raise SinglePhotoError("duplicate_id", f"control point ids must be unique, got {ids}")
        if any(not i for i in ids):
            raise SinglePhotoError("empty_id", "a control point id must not be empty")
        object.__setattr__(self, "points", points)
        fiducials = tuple(self.fiducials)
        fids = [f.id for f in fiducials]
        if len(set(fids)) != len(fids) or any(not i for i in fids):
            raise SinglePhotoError("duplicate_id", f"fiducial ids must be unique and not empty, got {fids}")
        object.__setattr__(self, "fiducials", fiducials)
        if self.interior not in INTERIOR_MODES:
            raise SinglePhotoError("bad_interior", f"the interior orientation is one of {', '.join(INTERIOR_MODES)}, "
                                                   f"got {self.interior!r}")
        pp_film = _finite(self.principal_point_film_mm, "principal point (film)")
        if len(pp_film) != 2:
            raise SinglePhotoError("bad_number", "the principal point on the film is two numbers (mm)")
        object.__setattr__(self, "principal_point_film_mm", pp_film)
        object.__setattr__(self, "plane_points", tuple(str(i) for i in self.plane_points))

    # ------------------------------------------------------------ the file section
    def to_section(self) -> dict[str, Any]:
        """The JSON object kept in the project's ``"single_photo"`` section (see the module docstring)."""
        return {
            "side": self.side,
            "focal_mm": self.focal_mm,
            "pixel_size_mm": self.pixel_size_mm,
            "principal_point_px": list(self.principal_point_px),
            "points": [{"id": p.id, "xy": list(p.xy), "xyz": None if p.xyz is None else list(p.xyz)}
                       for p in self.points],
            # written only when used, so a section of an older version saves back key for key
            **({"fiducials": [{"id": f.id, "xy": None if f.xy is None else list(f.xy),
                               "film_mm": None if f.film is None else list(f.film)} for f in self.fiducials]}
               if self.fiducials else {}),
            **({"interior": self.interior} if self.interior != "pixel" else {}),
            **({"principal_point_film_mm": list(self.principal_point_film_mm)}
               if self.principal_point_film_mm != (0.0, 0.0) else {}),
            **({"plane_points": list(self.plane_points)} if self.plane_points else {}),
        }

    @classmethod
    def from_section(cls, data: Any, side: str = "left") -> SinglePhotoState:
        """Read a ``"single_photo"`` section; ``side`` where it names none (or an unknown one).

        Raises
        ------
        SinglePhotoError
            When ``data`` is not a valid section (the caller keeps the file's section as it is).
        """
        try:
            points = tuple(ControlPoint(str(d["id"]), tuple(d["xy"]), None if d.get("xyz") is None else tuple(d["xyz"]))
                           for d in data.get("points", []))
            fiducials = tuple(Fiducial(str(d["id"]), None if d.get("xy") is None else tuple(d["xy"]),
                                       None if d.get("film_mm") is None else tuple(d["film_mm"]))
                              for d in data.get("fiducials", []))
            named = data.get("side", side)
            return cls(side=named if named in SIDES else side, focal_mm=data["focal_mm"],
                       pixel_size_mm=data["pixel_size_mm"], principal_point_px=tuple(data["principal_point_px"]),
                       points=points, fiducials=fiducials, interior=data.get("interior", "pixel"),
                       principal_point_film_mm=tuple(data.get("principal_point_film_mm", (0.0, 0.0))),
                       plane_points=tuple(data.get("plane_points", ())))
        except SinglePhotoError:
            raise
        except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
            raise SinglePhotoError("bad_section", f"the single-photograph section is not valid ({exc!r})") from None

    # ------------------------------------------------------------ reading
    def point(self, point_id: str) -> ControlPoint | None:
        return next((p for p in self.points if p.id == point_id), None)

    def usable_points(self) -> list[ControlPoint]:
        """The points with object coordinates (those the orientation uses), in order."""
        return [p for p in self.points if p.xyz is not None]

    def plane_marks(self) -> np.ndarray | None:
        """Mask over :meth:`usable_points` of the points marked as the plane (``None``: none marked)."""
        if not self.plane_points:
            return None
        marked = set(self.plane_points)
        return np.array([p.id in marked for p in self.usable_points()], bool)

    def fiducial(self, fiducial_id: str) -> Fiducial | None:
        return next((f for f in self.fiducials if f.id == fiducial_id), None)

    def fiducial_fit(self) -> FiducialFit | None:
        """The fit scanner -> film to the fiducials with both coordinates (``None`` in "pixel" mode)."""
        return None if self.interior == "pixel" else _fiducial_fit(self.fiducials, self.interior)

    def next_fiducial_to_measure(self) -> str:
        """The first fiducial with calibrated but no measured coordinates, else a fresh ``F<n>``."""
        waiting = next((f.id for f in self.fiducials if f.xy is None), None)
        if waiting is not None:
            return waiting
        used = [int(m.group(1)) for f in self.fiducials if (m := _FIDUCIAL_NUMBERED.match(f.id))]
        return f"F{max(used, default=0) + 1}"

    def fresh_id(self) -> str:
        """``C<n>``, one above the highest such id (a removed number is not handed out again while higher ones live)."""
        used = [int(m.group(1)) for p in self.points if (m := _NUMBERED.match(p.id))]
        return f"C{max(used, default=0) + 1}"

    def plane_control(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(N, 2)`` and X, Y ``(N, 2)`` of the control points on the plane (the first point's Z)."""
        usable = self.usable_points()
        xyz = np.array([p.xyz for p in usable], float).reshape(-1, 3)
        marked = self.plane_marks()
        on = plane_mask(xyz) if marked is None else marked
        return np.array([p.xy for p in usable], float).reshape(-1, 2)[on], xyz[on, :2]

    def suggested_gsd(self) -> float:
        """About the photograph's own ground resolution: control extent on the plane / extent in pixels."""
        px, xy = self.plane_control()
        if len(px) < 2:
            return 1.0
        ratio = np.linalg.norm(np.ptp(xy, axis=0)) / max(1e-9, float(np.linalg.norm(np.ptp(px, axis=0))))
        return float(f"{ratio:.2g}")

    # ------------------------------------------------------------ edits (each returns a new state)
    def _require(self, point_id: str) -> ControlPoint:
        found = self.point(point_id)
        if found is None:
            raise SinglePhotoError("unknown_point", f"no control point {point_id!r}")
        return found

    def _replaced(self, point_id: str, new: ControlPoint) -> SinglePhotoState:
        return replace(self, points=tuple(new if p.id == point_id else p for p in self.points))

    def with_point(self, point_id: str, xy: Sequence[float],
                   xyz: Sequence[float] | None = None) -> SinglePhotoState:
        """Measure ``point_id`` at ``xy`` (added at the end, or moved); ``xyz`` also sets its object coordinates."""
        old = self.point(point_id)
        if old is None:
            return replace(self, points=(*self.points, ControlPoint(point_id, tuple(xy),
                                                                    None if xyz is None else tuple(xyz))))
        return self._replaced(point_id, ControlPoint(point_id, tuple(xy), old.xyz if xyz is None else tuple(xyz)))

    def moved(self, point_id: str, xy: Sequence[float]) -> SinglePhotoState:
        """``point_id`` at the pixel position ``xy``."""
        old = self._require(point_id)
        return self._replaced(point_id, replace(old, xy=tuple(xy)))

    def with_object_xyz(self, point_id: str, xyz: Sequence[float] | None) -> SinglePhotoState:
        """``point_id`` with object coordinates ``xyz`` (``None``: not known, the point is not used)."""
        old = self._require(point_id)
        return self._replaced(point_id, replace(old, xyz=None if xyz is None else tuple(xyz)))

    def without(self, point_id: str) -> SinglePhotoState:
        """The state without ``point_id``."""
        self._require(point_id)
        return replace(self, points=tuple(p for p in self.points if p.id != point_id))

    def renamed(self, point_id: str, new_id: str) -> SinglePhotoState:
        """``point_id`` called ``new_id`` (not empty, not another point's id)."""
        old = self._require(point_id)
        new_id = str(new_id).strip()
        if not new_id:
            raise SinglePhotoError("empty_id", f"Point {point_id}: an id must not be empty")
        if new_id != point_id and self.point(new_id) is not None:
            raise SinglePhotoError("duplicate_id", f"Point {point_id}: the id {new_id!r} is already used")
        return self._replaced(point_id, replace(old, id=new_id))

    def with_camera(self, focal_mm: float | None = None, pixel_size_mm: float | None = None,
                    principal_point_px: Sequence[float] | None = None) -> SinglePhotoState:
        """The same points seen by another camera (``None`` keeps a value)."""
        return replace(self, focal_mm=self.focal_mm if focal_mm is None else focal_mm,
                       pixel_size_mm=self.pixel_size_mm if pixel_size_mm is None else pixel_size_mm,
                       principal_point_px=self.principal_point_px if principal_point_px is None
                       else tuple(principal_point_px))

    def with_points(self, points: Iterable[ControlPoint]) -> SinglePhotoState:
        """All control points replaced by ``points``."""
        return replace(self, points=tuple(points))

    def merged(self, points: Iterable[ControlPoint]) -> SinglePhotoState:
        """``points`` first (replacing points of the same id), then the other points of this state."""
        first = tuple(points)
        known = {p.id for p in first}
        return replace(self, points=first + tuple(p for p in self.points if p.id not in known))

    def with_measured_control(self, ids: Sequence[str], rows: np.ndarray) -> SinglePhotoState:
        """Rows ``x, y, X, Y, Z`` by id (a control CSV): existing points updated in place, new ones appended."""
        state = self
        for pid, row in zip(ids, np.asarray(rows, float).reshape(-1, 5)):
            state = state.with_point(pid, row[:2], row[2:5])
        return state

    def with_object_coordinates(self, ids: Sequence[str], xyz: np.ndarray) -> tuple[SinglePhotoState, list[str]]:
        """Object coordinates ``X, Y, Z`` by id for the points measured; returns the state and the ids not measured."""
        state, unknown = self, []
        for pid, row in zip(ids, np.asarray(xyz, float).reshape(-1, 3)):
            if state.point(pid) is None:
                unknown.append(pid)
            else:
                state = state.with_object_xyz(pid, row)
        return state, unknown

    def with_fiducial(self, fiducial_id: str, xy: Sequence[float] | None = None,
                      film: Sequence[float] | None = None) -> SinglePhotoState:
        """Fiducial ``fiducial_id`` measured at ``xy`` and / or with calibrated ``film`` (added at the end, or updated)."""
        old = self.fiducial(fiducial_id)
        new = Fiducial(fiducial_id, (old.xy if old else None) if xy is None else tuple(xy),
                       (old.film if old else None) if film is None else tuple(film))
        if old is None:
            return replace(self, fiducials=(*self.fiducials, new))
        return replace(self, fiducials=tuple(new if f.id == fiducial_id else f for f in self.fiducials))

    def without_fiducial(self, fiducial_id: str) -> SinglePhotoState:
        if self.fiducial(fiducial_id) is None:
            raise SinglePhotoError("unknown_point", f"no fiducial {fiducial_id!r}")
        return replace(self, fiducials=tuple(f for f in self.fiducials if f.id != fiducial_id))

    def with_fiducial_rows(self, ids: Sequence[str], rows: np.ndarray, columns: Sequence[str]) -> SinglePhotoState:
        """Rows of a fiducial CSV (``x, y, film_x, film_y`` or ``film_x, film_y``) by id: updated or appended."""
        state = self
        rows = np.asarray(rows, float).reshape(len(ids), len(columns))
        for fid, row in zip(ids, rows):
            values = dict(zip(columns, row))
            xy = (values["x"], values["y"]) if "x" in values else None
            state = state.with_fiducial(fid, xy, (values["film_x"], values["film_y"]))
        return state

    def with_interior(self, interior: str | None = None,
                      principal_point_film_mm: Sequence[float] | None = None) -> SinglePhotoState:
        """Another interior orientation ("pixel", "affine", "projective") and / or film principal point."""
        return replace(self, interior=self.interior if interior is None else interior,
                       principal_point_film_mm=self.principal_point_film_mm if principal_point_film_mm is None
                       else tuple(principal_point_film_mm))

    def with_plane_points(self, ids: Iterable[str]) -> SinglePhotoState:
        """The control points marked as the plane (empty: the robust best-fit plane)."""
        return replace(self, plane_points=tuple(ids))

    def on_side(self, side: str, points: Iterable[ControlPoint],
                principal_point_px: Sequence[float] | None = None) -> SinglePhotoState:
        """The other photograph: its ``points`` (pixels of one image do not belong to the other), its principal point."""
        return replace(self, side=side, points=tuple(points),
                       principal_point_px=self.principal_point_px if principal_point_px is None
                       else tuple(principal_point_px))


@lru_cache(maxsize=16)
def _fiducial_fit(fiducials: tuple[Fiducial, ...], model: str) -> FiducialFit:
    """The fit of the complete fiducials (states are immutable: one fit per set of fiducials).

    Too few complete ones: the message says what is missing, the measurement on the scan of marks whose
    film coordinates are calibrated, or the calibration of measured marks.
    """
    done = [f for f in fiducials if f.complete]
    need = MIN_FIDUCIALS.get(model, 0)
    if len(done) < need:
        calibrated = sum(f.film is not None for f in fiducials)
        measured = sum(f.xy is not None for f in fiducials)
        if calibrated >= need:
            message = (f"measure at least {need} fiducials (Measure fiducials): the {model} interior orientation "
                       f"needs {need} measured marks with calibrated film coordinates; {len(done)} of the "
                       f"{calibrated} calibrated marks {'is' if len(done) == 1 else 'are'} measured")
        elif measured >= need:
            message = (f"the {model} interior orientation needs at least {need} fiducials with calibrated film "
                       f"coordinates (import the camera's calibration); {len(done)} of the {measured} measured "
                       f"marks {'has' if len(done) == 1 else 'have'} them")
        else:
            message = (f"the {model} interior orientation needs at least {need} fiducials measured on the scan "
                       f"and with calibrated film coordinates; {len(done)} {'is' if len(done) == 1 else 'are'} "
                       f"({calibrated} calibrated, {measured} measured)")
        return FiducialFit.failed("too_few_fiducials", message)
    return fit_fiducials(np.array([f.xy for f in done], float).reshape(-1, 2),
                         np.array([f.film for f in done], float).reshape(-1, 2), model)


def interior_orientation_lines(state: SinglePhotoState) -> list[str]:
    """The interior orientation as lines of the results text."""
    fit = state.fiducial_fit()
    if fit is None:
        return [f"Interior orientation: pixel size {1000 * state.pixel_size_mm:.4g} µm, principal point "
                f"({state.principal_point_px[0]:.2f}, {state.principal_point_px[1]:.2f}) px"]
    if not fit:
        return textwrap.wrap(f"Interior orientation ({state.interior}): {fit.error_message}", 64, subsequent_indent="  ")
    sx, sy = fit.pixel_size_um
    x0, y0 = state.principal_point_film_mm
    return [f"Interior orientation: {fit.model} from {len(fit.residuals_um)} fiducials",
            f"  rms {fit.rms_um:.2f} µm, sigma0 {fit.sigma0_um:.2f} µm ({fit.dof} dof)",
            f"  pixel {sx:.4f} x {sy:.4f} µm, rotation {fit.rotation_deg:.4f}°, shear {fit.shear_deg:.4f}°"
            + (", mirrored" if fit.mirrored else ""),
            f"  principal point x0 {x0:.4f}, y0 {y0:.4f} mm (fiducial system)"]


def control_points_of_project(project: Project | None, side: str) -> list[ControlPoint]:
    """The project's points measured in the ``side`` photograph that have object coordinates."""
    if project is None:
        return []
    return [ControlPoint(p.id, p.xy(side), p.object_xyz) for p in project
            if p.object_xyz is not None and p.xy(side) is not None]


def centred_principal_point(image_size: tuple[int, int] | None) -> tuple[float, float] | None:
    """The image centre ``((W - 1) / 2, (H - 1) / 2)`` in pixels (pixel centres at integers), or ``None``."""
    if image_size is None:
        return None
    width, height = image_size
    return ((width - 1) / 2.0, (height - 1) / 2.0)


def orient(state: SinglePhotoState) -> PhotographOrientation:
    """The orientation of the photograph from the state's control points (tests False with the reason).

    The 8-parameter transformation film -> control plane and the approximation from it (paper 1.6), then the
    collinearity resection with all points (:func:`apdesk.core.resection.orient_photograph`).
    """
    fit = state.fiducial_fit()
    if fit is not None and not fit:  # the interior orientation comes first: measure the fiducials
        return PhotographOrientation.failed(fit.error_code, f"Interior orientation: {fit.error_message}")
    usable = state.usable_points()
    if not usable:
        return PhotographOrientation.failed("too_few_points", "measure control points and type their X, Y, Z")
    px = np.array([p.xy for p in usable], float).reshape(-1, 2)
    xyz = np.array([p.xyz for p in usable], float).reshape(-1, 3)
    if fit is None:
        film = film_from_pixels(px, state.pixel_size_mm, state.principal_point_px)
    else:
        film = fit.film_from_scanner(px) - np.asarray(state.principal_point_film_mm)
    return orient_photograph(film, xyz, state.focal_mm, plane_marked=state.plane_marks())


def pixel_offsets_of_state(state: SinglePhotoState, xy: Sequence[float], d_film: np.ndarray) -> np.ndarray:
    """A film offset ``(2,)`` [mm] (dx right, dy up) at pixel ``xy`` as a pixel offset ``(2,)`` (dy down)."""
    fit = state.fiducial_fit()
    if fit:
        return fit.pixel_offsets(np.asarray(xy, float), np.asarray(d_film, float))[0]
    return pixel_offsets_from_film(np.asarray(d_film, float), state.pixel_size_mm)[0]


def pixel_size_of_state(state: SinglePhotoState) -> float:
    """The mean size of a pixel on the film [mm]: the state's, or the fiducial fit's."""
    fit = state.fiducial_fit()
    return float(np.mean(fit.pixel_size_um)) / 1000.0 if fit else state.pixel_size_mm


def residuals_by_id(state: SinglePhotoState, solution: PhotographOrientation | None) -> dict[str, np.ndarray]:
    """Film residuals ``(dx, dy)`` [mm] (dx right, dy up) of the used points, by id; empty when not resected."""
    if not solution or solution.resection is None:
        return {}
    usable = state.usable_points()
    if len(usable) != len(solution.resection.residuals):
        return {}
    return {p.id: r for p, r in zip(usable, solution.resection.residuals)}


def nice_factor(value: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``value`` (>= 1)."""
    if not math.isfinite(value) or value <= 1.0:
        return 1.0
    k = math.floor(math.log10(value))
    for m in (5.0, 2.0, 1.0):
        if m * 10**k <= value:
            return m * 10**k
    return 10.0**k


@dataclass(frozen=True)
class ResidualDrawing:
    """The residual vectors as drawn on the photograph, exaggerated by ``factor``.

    Attributes
    ----------
    xy : ndarray, shape (2N, 2)
        Pixel end points in pairs: each control point, then its point plus ``factor`` times its residual.
    factor : float
        The exaggeration (1, 2 or 5 x 10^k: the longest vector about :data:`VECTOR_FRACTION` of the diagonal).
    note : str
        The scale note shown under the image ("" when there is nothing to say).
    """

    xy: np.ndarray
    factor: float = 1.0
    note: str = ""


def residual_drawing(state: SinglePhotoState, solution: PhotographOrientation | None,
                     image_size: tuple[int, int] | None) -> ResidualDrawing:
    """The residual vectors of the resection in pixels, with their exaggeration and scale note."""
    none = np.zeros((0, 2))
    residuals = residuals_by_id(state, solution)
    s = pixel_size_of_state(state)
    longest = max((float(np.hypot(*r)) for r in residuals.values()), default=0.0) / s  # px
    if image_size is None or not residuals:
        return ResidualDrawing(none)
    if longest < NEGLIGIBLE_RESIDUAL_PX:  # exact data: magnifying rounding noise would only mislead
        return ResidualDrawing(none, note=f"Residuals below {NEGLIGIBLE_RESIDUAL_PX:g} px: no vectors drawn")
    factor = nice_factor(VECTOR_FRACTION * math.hypot(*image_size) / longest)
    ends = []
    for p in state.points:
        r = residuals.get(p.id)
        if r is not None:
            # film residual (dx right, dy up) -> pixels (dx right, dy down)
            d = pixel_offsets_of_state(state, p.xy, factor * np.asarray(r))
            ends += [p.xy, (p.xy[0] + d[0], p.xy[1] + d[1])]
    bar_um = 10.0 ** round(math.log10(max(1e-3, 1000 * longest * s)))
    note = (f"Residual vectors × {factor:g}: {bar_um:g} µm in the image is drawn "
            f"{factor * bar_um / 1000 / s:.0f} px long; longest residual {1000 * longest * s:.1f} µm")
    return ResidualDrawing(np.array(ends, float).reshape(-1, 2), factor, note)


def vanishing_line_in_view(state: SinglePhotoState, solution: PhotographOrientation | None,
                           image_size: tuple[int, int] | None) -> np.ndarray | None:
    """End points ``(2, 2)`` [px] of the control plane's vanishing line where it crosses the image, else ``None``.

    The film line mapped to the plane's infinity is the first row of ``M*`` (Eq. 1.6.5).
    """
    if image_size is None or solution is None or not solution.fit:
        return None
    fit = state.fiducial_fit()
    if fit:
        line = fit.pixel_line(solution.fit.M_star[0], state.principal_point_film_mm)
    else:
        line = pixel_line_from_film_line(solution.fit.M_star[0], state.pixel_size_mm, state.principal_point_px)
    return line_segment_in_rectangle(line, *image_size)


CONVENTIONS_TEXT = ["Conventions",
                    "  film: x right, y up, origin at the principal point [mm]",
                    "        x_film = (x - px) s,  y_film = -(y - py) s",
                    "  object: right-handed, Z up",
                    "  M = R3(kappa) R2(phi) R1(omega), object -> image",
                    "  x = -f m1.(X - XL) / m3.(X - XL), y likewise with m2"]


def note_quantities_lines(quantities) -> list[str]:
    """The eight-parameter note's intermediate quantities as lines of the results text (empty: none)."""
    if not quantities:
        return []
    lines = ["Eight-parameter note (EIGHT-PARAMETER-NOTES.md 3.2, steps 4-11)"]
    for q in quantities:
        unit = "°" if q.unit == "rad" else (" mm" if q.unit == "mm" else "")
        lines.append(f"  {q.symbol:<3}{q.display_value:15.6f}{unit:<4} {q.equation}")
    lines.append("  d, e, h', h: plane frame about the plane points' centroid; d', e': film about their images'")
    return lines


def orientation_report(state: SinglePhotoState, solution: PhotographOrientation | None) -> str:
    """The results text: refined orientation first, then how it was reached (8 parameters, approximation), conventions."""
    if solution is None:
        return "\n".join(CONVENTIONS_TEXT)
    lines: list[str] = []
    if not solution:
        lines += textwrap.wrap(f"Not oriented: {solution.error_message}", 64, subsequent_indent="  ") + [""]
    fit, ap, res = solution.fit, solution.approximation, solution.resection
    usable = state.usable_points()
    plane = solution.control_plane
    z_plane = float(plane.point[2]) if plane is not None else (float(usable[0].xyz[2]) if usable else 0.0)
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
                  f"({res.rms_image / pixel_size_of_state(state):.3f} px)",
                  f"  sigma0 {1000 * res.sigma0:.2f} µm"]
        S = scheimpflug_line_on_plane(res.M, p[3:], z_plane)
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
        quantities = note_quantities_lines(solution.note_quantities)
        if quantities:
            lines += quantities + [""]
    if plane is not None:
        lines += textwrap.wrap(plane.explanation([p.id for p in usable]), 64, subsequent_indent="  ") + [""]
    lines += interior_orientation_lines(state) + [""]
    if fit:
        c = fit.as_dict()
        where = f"Z = {z_plane:g}" if plane is None or plane.horizontal else "the plane frame"
        lines += [f"8-parameter transformation, film mm -> plane ({int(solution.plane.sum())} points on {where})"]
        lines += ["  " + "   ".join(f"{k} = {c[k]:<12.6g}" for k in row).rstrip()
                  for row in (("a0", "a1", "a2"), ("b0", "b1", "b2"), ("c1", "c2"))]
        lines += [f"  rms {fit.rms_plane:.4g} on the plane, {1000 * fit.rms_image:.2f} µm in the image", ""]
    return "\n".join(lines + CONVENTIONS_TEXT)


class SinglePhotoModel:
    """The single-photograph state of one project, kept in its ``"single_photo"`` section, with a change event.

    Parameters
    ----------
    project : Project or None
        The document (``None``: a tool without a workspace; the state then lives here only).
    side : {"left", "right"}
        The photograph shown when the project has no (valid) section.
    image_size : (int, int) or None
        ``(width, height)`` of that photograph: a new state puts the principal point at its centre.

    Signals
    -------
    changed()
        After every change of :attr:`state` (an edit, undo / redo, another project adopted).

    Notes
    -----
    :attr:`stored` says whether the project holds the section. Adopting a project never writes it (opening
    the tool is no edit); :meth:`set_state` does — it is what the undo commands call.
    """

    def __init__(self, project: Project | None = None, side: str = "left",
                 image_size: tuple[int, int] | None = None) -> None:
        self.changed = Signal()
        self._project: Project | None = None
        self._state = SinglePhotoState(side=side)
        self._stored = False
        self._solution: PhotographOrientation | None = None
        self.adopt(project, side, image_size)

    @property
    def project(self) -> Project | None:
        return self._project

    @property
    def state(self) -> SinglePhotoState:
        return self._state

    @property
    def stored(self) -> bool:
        """True when the project holds this state in its section (False: a default nobody edited yet)."""
        return self._stored

    @property
    def solution(self) -> PhotographOrientation:
        """The orientation of the current state (computed once per state)."""
        if self._solution is None:
            self._solution = orient(self._state)
        return self._solution

    def adopt(self, project: Project | None, side: str | None = None,
              image_size: tuple[int, int] | None = None) -> None:
        """Show ``project``: its saved section when valid, else its control points on ``side`` (writes nothing)."""
        side = side or self._state.side
        self._project = project
        section = project.extra_sections.get(SINGLE_PHOTO_SECTION) if project is not None else None
        state = None
        if isinstance(section, dict):
            try:
                state = SinglePhotoState.from_section(section, side)
            except SinglePhotoError:
                state = None  # kept in the file as it is; the tool starts from the project's points
        self._stored = state is not None
        if state is None:
            state = SinglePhotoState(side=side, principal_point_px=centred_principal_point(image_size) or (0.0, 0.0),
                                     points=tuple(control_points_of_project(project, side)))
        self._show(state)

    def set_state(self, state: SinglePhotoState, stored: bool = True) -> None:
        """Make ``state`` current and keep it in the project's section (``stored=False``: remove the section)."""
        write_section(self._project, state, stored)
        self._stored = stored and self._project is not None
        self._show(state)

    def _show(self, state: SinglePhotoState) -> None:
        self._state = state
        self._solution = None
        self.changed.emit()


def write_section(project: Project | None, state: SinglePhotoState, stored: bool = True) -> None:
    """Put ``state`` into ``project``'s ``"single_photo"`` section (``stored=False``: take the section out)."""
    if project is None:
        return
    if stored:
        project.extra_sections[SINGLE_PHOTO_SECTION] = state.to_section()
    else:
        project.extra_sections.pop(SINGLE_PHOTO_SECTION, None)
