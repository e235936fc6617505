"""The normal-case export, once for every caller: inputs → solution → verified pair → guards → files.

``apdesk export`` (:mod:`apdesk.cli.export`) and the export dialog (:mod:`apdesk.qt.export_dialog`) are thin
callers of this module; neither computes, guards or writes anything itself. The steps:

1. :class:`ExportInputs` — what the export reads: the measured points, the two photographs, the settings
   (axis point, normal-case method) and every other file it was read from (point CSV, project file, control
   CSV). Reading them is the caller's business (io); the export names them only to guard them.
2. :func:`plan_export` — the solution (the caller's, e.g. the window's, or solved here once, with the method of
   the options or the settings) and the verified :class:`~apdesk.export.normal_case_pair.NormalCasePair` of the
   chosen method (:func:`~apdesk.export.normal_case_pair.normal_case_pair_from_solution`: the solution's own
   normal case, :func:`apdesk.core.normal_case.normal_case_of_pair`, so the solve and the export report the same
   z_N, T', T'' and centres). A pair that fails its checks raises :class:`ExportRefused`.
3. :func:`check_output_dir` — the guards: no output file may be any input file, whatever its name (compared as
   files, :func:`os.path.samefile`: hard links, symlinks and case-insensitive names included), and nothing is
   written into apdesk's bundled data or code.
4. :func:`write_export` — the guards again, then the all-or-nothing write of the images, the anaglyph and the
   one ``normal_case.json`` (:func:`apdesk.export.writer.export_normal_case_pair`), whose ``inputs`` record
   (paths and image sizes) is written here for every caller alike.

:func:`run_export` is steps 2–4 in one call (what the command line does).
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

import apdesk
from apdesk.bundled_data import installed_resources
from apdesk.core.normal_case import DEFAULT_NORMAL_CASE_METHOD, NORMAL_CASE_METHODS
from apdesk.errors import ApdeskError
from apdesk.export.normal_case_pair import MAX_VERTICAL_PARALLAX_RMS, NormalCasePair, normal_case_pair_from_solution
from apdesk.export.writer import export_normal_case_pair, output_names
from apdesk.project.diagnostics import MisclickCheck, misclick_check_of_points
from apdesk.project.model import Point, Project
from apdesk.project.solve import normal_case_method_from_settings, solve_with_settings

logger = logging.getLogger(__name__)

#: Kinds of input file, as named in a refusal.
LEFT_IMAGE, RIGHT_IMAGE = "the left image", "the right image"
POINT_CSV, PROJECT_FILE, CONTROL_CSV = "the point CSV", "the project file", "the control-point CSV"

ImageSize = tuple[int, int]


class ExportRefused(ApdeskError):
    """The export cannot or must not run: bad input, a failed solve or check, or an output that is an input.

    ``code`` names the class (as the CLI's JSON error), ``message`` is one line for the user, ``stage`` says where
    it stopped: ``"inputs"``, ``"solve"`` (the pair is not solved), ``"normal_case"`` or ``"output"``.
    """

    def __init__(self, code: str, message: str, stage: str = "inputs"):
        super().__init__(code, message)
        self.stage = stage


@dataclass(frozen=True)
class ExportInputs:
    """What one export reads.

    Attributes
    ----------
    points : sequence of Point
        The measured points (basic points by role; check points are verified, not solved with).
    left_image, right_image : Path
        The photographs.
    settings : mapping
        Project settings: ``axis_point`` and ``normal_case_method`` are used.
    files : tuple of (kind, Path)
        Every other file the inputs were read from (point CSV, project file, control CSV), guarded like the
        photographs.
    """

    points: Sequence[Point]
    left_image: Path
    right_image: Path
    settings: Mapping[str, Any] = field(default_factory=dict)
    files: tuple[tuple[str, Path], ...] = ()

    @classmethod
    def from_project(cls, project: Project, files: Sequence[tuple[str, Path]] = ()) -> "ExportInputs":
        """The inputs of a project (its file, when saved, is an input too); ``ExportRefused`` without images."""
        left, right = project.images.get("left"), project.images.get("right")
        if left is None or right is None:
            where = f"{project.path}: " if project.path else ""
            raise ExportRefused("missing_image",
                                f"{where}the project names no {'left' if left is None else 'right'} image")
        own = ((PROJECT_FILE, Path(project.path)),) if project.path else ()
        return cls(project.points, Path(left), Path(right), dict(project.settings), own + tuple(files))

    def guarded_files(self) -> list[tuple[str, Path]]:
        """Every input file with its kind: the two photographs first."""
        return [(LEFT_IMAGE, Path(self.left_image)), (RIGHT_IMAGE, Path(self.right_image)), *self.files]


@dataclass(frozen=True)
class ExportOptions:
    """The choices of one export (the CLI's options, the dialog's boxes).

    ``method=None`` takes the settings' ``normal_case_method`` (3.3 without one). ``protected_dirs``: folders
    never written into besides apdesk's own code and its demo data (:func:`protected_directories`).
    """

    method: str | None = None
    frame: str = "full"
    projective_correction: bool = True
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS
    fmt: str = "png"
    interpolation: str = "linear"
    with_side_by_side: bool = False
    homographies_only: bool = False
    protected_dirs: tuple[Path, ...] = ()
    allow_suspicious_points: bool = False
    #: The two normal-case images / the anaglyph (``apdesk export`` writes both; a batch may ask for one).
    with_normal: bool = True
    with_anaglyph: bool = True

    def output_names(self) -> list[str]:
        """The files this export writes, in commit order."""
        return output_names(self.fmt, self.with_side_by_side, self.homographies_only, with_normal=self.with_normal,
                            with_anaglyph=self.with_anaglyph)


def chosen_method(settings: Mapping[str, Any], method: str | None = None) -> str:
    """The normal-case method: ``method`` if given, else the settings' ``normal_case_method``, else 3.3.

    Raises :class:`ExportRefused` for a method that is neither 3.3 nor 3.2.
    """
    if method is not None:
        if method not in NORMAL_CASE_METHODS:
            raise ExportRefused("bad_arguments", f"the normal-case method must be one of "
                                                 f"{', '.join(NORMAL_CASE_METHODS)}, got {method!r}")
        return method
    try:
        return normal_case_method_from_settings(dict(settings))
    except ValueError as exc:
        raise ExportRefused("bad_setting", str(exc)) from None


def solve_inputs(inputs: ExportInputs, method: str | None = None) -> Any:
    """The stereo solution of the inputs' points, as the window solves a project (settings for what is not given)."""
    return solve_with_settings(list(inputs.points), dict(inputs.settings), method=method)


def plan_export(inputs: ExportInputs, options: ExportOptions, sizes: tuple[ImageSize, ImageSize],
                solution: Any = None) -> NormalCasePair:
    """The verified normal-case pair of the inputs for the options.

    Parameters
    ----------
    inputs, options
        What to export and how.
    sizes : ((w, h), (w, h))
        Pixel sizes of the left and right photograph.
    solution : StereoSolution, optional
        A solution of exactly these points (the window's); solved here when missing or failed.

    Raises
    ------
    ExportRefused
        The pair cannot be solved, or its normal case fails a check (the code and message of the failure).
    """
    if not (options.max_vertical_parallax > 0):
        raise ExportRefused("bad_arguments", "the vertical-parallax limit must be a positive number of pixels")
    method = chosen_method(inputs.settings, options.method)
    logger.debug("planning the export: %d points, method %s, frame %s, sizes %s", len(inputs.points), method,
                 options.frame, sizes)
    if not solution:
        solution = solve_inputs(inputs, method)
    if not solution:
        logger.info("no export: the pair is not solved (%s)", getattr(solution, "error_code", None))
        raise ExportRefused(getattr(solution, "error_code", None) or "solve_failed",
                            f"the stereo pair cannot be solved: {getattr(solution, 'error_message', '')}", "solve")
    pair = normal_case_pair_from_solution(solution, inputs.points, sizes[0], sizes[1], method=method,
                                          frame=options.frame, projective_correction=options.projective_correction,
                                          max_vertical_parallax=options.max_vertical_parallax)
    if not pair:
        message = f"no normal-case export: {pair.error_message}"
        if pair.error_code == "vertical_parallax":
            message += (suspicious_points_text(misclick_check_of_points(inputs.points, solution))
                        or largest_parallax_text(pair))
        logger.info("no export: the normal case fails its check (%s)", pair.error_code)
        raise ExportRefused(pair.error_code or "normal_case_failed", message, "normal_case")
    if not options.allow_suspicious_points:
        # the optimal fit shares a mis-click between both images, so the vertical parallax alone can pass it
        check = misclick_check_of_points(inputs.points, solution)
        if check and check.suspicious:
            logger.info("no export: the mis-click check flags %d points", len(check.suspicious))
            raise ExportRefused("suspicious_points", "no normal-case export: the mis-click check flags measured "
                                f"points{suspicious_points_text(check)} (or export anyway: --allow-suspicious-points)",
                                "normal_case")
    return pair


def suspicious_points_text(check: MisclickCheck) -> str:
    """What a refusal for large residuals adds: the points the mis-click check flags, with its figures.

    ``"; suspicious: 7 (4.09 px off its epipolar line, studentised 11.2 > 3.9)"`` — the points table's rule
    (:func:`apdesk.project.diagnostics.misclick_check_of_points`); ``""`` when it flags none or cannot judge.
    """
    if not check or not check.suspicious:
        return ""
    items = []
    for p in check.suspicious:
        residual = f"{p.residual_px:.2f} px off its epipolar line, " if math.isfinite(p.residual_px) else ""
        items.append(f"{p.id} ({residual}studentised {p.studentised:.1f} > {check.limit:.1f})")
    plural = "s" if len(items) > 1 else ""
    return f"; suspicious point{plural}: {', '.join(items)} \u2014 re-measure or make a check point"


def largest_parallax_text(pair: NormalCasePair, count: int = 3) -> str:
    """Where to look when the mis-click check names no point: the ``count`` largest vertical parallaxes.

    ``"; largest vertical parallax: M52 5.75 px, M17 4.10 px, M3 3.20 px"`` — the row difference of each
    measured point in the normal-case pair (``pair.points``), the figure whose rms the check compares with its
    limit; ``""`` without points.
    """
    parallax = [(abs(p["left"][1] - p["right"][1]), str(p["id"])) for p in pair.points]
    parallax = sorted((item for item in parallax if math.isfinite(item[0])), key=lambda item: -item[0])[:count]
    if not parallax:
        return ""
    return "; largest vertical parallax: " + ", ".join(f"{pid} {v:.2f} px" for v, pid in parallax)


#: Readable titles of the refusal codes (:attr:`ExportRefused.code`), for a dialog's header.
REFUSAL_TITLES = {
    "vertical_parallax": "Vertical parallax too large",
    "suspicious_points": "Suspicious measured points",
    "folded": "The normal case folds a photograph",
    "too_distorted": "The normal case distorts too much",
    "degenerate_frame": "No usable normal-case frame",
    "solve_failed": "The pair is not solved",
    "output_is_input": "The output would overwrite an input",
    "protected_output": "The output folder is protected",
    "bad_input": "Unusable input",
    "bad_arguments": "Unusable option",
}


def refusal_title(code: str | None) -> str:
    """A readable title for a refusal code: ``"Vertical parallax too large"`` for ``"vertical_parallax"``."""
    if not code:
        return "No export"
    return REFUSAL_TITLES.get(code) or code.replace("_", " ").capitalize()


def refusal_sentence(message: str) -> str:
    """A refusal message as one sentence for a dialog: "No export" said once, capitalised, a full stop."""
    text = message.strip().rstrip(".")
    if not text.lower().startswith("no "):
        text = f"no export: {text}"
    return text[:1].upper() + text[1:] + "."


# ---- the guards ----------------------------------------------------------------------------------------------
def protected_directories(extra: Sequence[Path] = ()) -> list[Path]:
    """Folders an export never writes into: apdesk's code, its demo data, and ``extra``.

    The demo data is the folder the demo finder uses (:func:`apdesk.bundled_data.installed_resources`): the
    installed package's ``apdesk/resources`` whatever the install scheme (``--user`` included), a checkout's
    ``resources/``, or ``APDESK_RESOURCES``.
    """
    return [Path(apdesk.__file__).resolve().parent, *(p.resolve() for p in installed_resources()),
            *(Path(p).resolve() for p in extra)]


def is_protected(directory: Path, extra: Sequence[Path] = ()) -> bool:
    """True if ``directory`` is, or lies inside, one of :func:`protected_directories` (``extra`` included)."""
    resolved = Path(directory).expanduser().resolve()
    return any(resolved == p or p in resolved.parents for p in protected_directories(extra))


def _same_file(a: Path, b: Path) -> bool:
    """``a`` and ``b`` are one file (or, where one does not exist, one resolved path)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (or cannot be examined): compare where they would be
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def check_output_dir(out_dir: Path, inputs: ExportInputs, options: ExportOptions) -> None:
    """Refuse an output folder where the export would write over an input or into apdesk's own files.

    Every output name (:meth:`ExportOptions.output_names`) in ``out_dir`` is compared with every input file
    (:meth:`ExportInputs.guarded_files`) as a file, not by name.

    Raises
    ------
    ExportRefused
        ``output_is_input`` naming the file and its kind, or ``protected_output``.
    """
    out_dir = Path(out_dir).expanduser()
    if not str(out_dir).strip():
        raise ExportRefused("bad_arguments", "the output folder is empty; name one", "output")
    if out_dir.exists() and not out_dir.is_dir():
        raise ExportRefused("bad_output", f"{out_dir}: exists and is not a directory", "output")
    if is_protected(out_dir, options.protected_dirs):
        logger.info("no export into %s: apdesk's own files", out_dir)
        raise ExportRefused("protected_output", f"{out_dir} belongs to apdesk's own files (the bundled demo data "
                                                "or the program); choose another output folder", "output")
    refuse_writing_over_inputs([out_dir / name for name in options.output_names()], inputs.guarded_files(),
                               "output_is_input", "choose another output folder")


def refuse_writing_over_inputs(targets: Sequence[Path], inputs: Sequence[tuple[str, Path]], code: str,
                               advice: str) -> None:
    """Raise :class:`ExportRefused` (``code``) if any output path is one of the input files (kind, path).

    Compared as files (:func:`os.path.samefile`: hard links, symbolic links, other spellings of the same path),
    else as resolved paths when a target does not exist yet; the message names the file and the input's kind.
    Also the guard of ``apdesk rectify`` (its image and world file against the photograph and the control CSV).
    """
    for target in map(Path, targets):
        for kind, source in inputs:
            if _same_file(target, Path(source)):
                raise ExportRefused(code, f"{target} is an input of this export ({kind}); {advice}", "output")


def inputs_record(inputs: ExportInputs, sizes: tuple[ImageSize, ImageSize]) -> dict[str, Any]:
    """The ``inputs`` object of ``normal_case.json``: the photographs and their pixel sizes."""
    return {"inputs": {"left": str(inputs.left_image), "right": str(inputs.right_image),
                       "left_size": [int(v) for v in sizes[0]], "right_size": [int(v) for v in sizes[1]]}}


def write_export(pair: NormalCasePair, inputs: ExportInputs, options: ExportOptions, out_dir: Path,
                 sizes: tuple[ImageSize, ImageSize], load_image: Callable[[Path], np.ndarray], *,
                 progress: Callable[[float, str], None] | None = None,
                 cancelled: Callable[[], bool] | None = None, outputs: Any = None) -> list[Path]:
    """Guard the output folder, then write the pair all-or-nothing; returns the files written.

    ``load_image(path)`` reads a photograph (RGB or grey, uint8/uint16); it is not called with
    ``options.homographies_only``. ``progress`` / ``cancelled`` / ``outputs`` (an
    :class:`~apdesk.export.writer.OutputSet` of ``out_dir`` that the caller commits, with other products) as
    :func:`apdesk.export.writer.export_normal_case_pair` (cancellation raises
    :class:`apdesk.export.resample.ExportCancelled` and leaves nothing new behind).
    """
    check_output_dir(out_dir, inputs, options)
    left, right = Path(inputs.left_image), Path(inputs.right_image)
    logger.info("exporting the normal-case pair of %s and %s to %s (%s, %s)", left.name, right.name, out_dir,
                options.fmt, ", ".join(options.output_names()))
    written = export_normal_case_pair(
        pair, Path(out_dir).expanduser(), lambda: load_image(left), lambda: load_image(right), fmt=options.fmt,
        interpolation=options.interpolation, with_side_by_side=options.with_side_by_side,
        homographies_only=options.homographies_only, progress=progress, cancelled=cancelled,
        extra_json=inputs_record(inputs, sizes), outputs=outputs, with_normal=options.with_normal,
        with_anaglyph=options.with_anaglyph)
    logger.info("export %s: %d files in %s", "written" if outputs is None else "ready to commit", len(written),
                out_dir)
    return written


@dataclass
class ExportResult:
    """What :func:`run_export` did: the verified pair and the files written."""

    pair: NormalCasePair
    written: list[Path]


def run_export(inputs: ExportInputs, options: ExportOptions, out_dir: Path, *,
               image_size: Callable[[Path], ImageSize], load_image: Callable[[Path], np.ndarray],
               solution: Any = None, progress: Callable[[float, str], None] | None = None,
               cancelled: Callable[[], bool] | None = None) -> ExportResult:
    """The whole export: sizes → :func:`plan_export` → :func:`write_export`.

    The output folder is checked before anything is computed, so a refused folder costs nothing.
    """
    check_output_dir(out_dir, inputs, options)
    sizes = image_size(Path(inputs.left_image)), image_size(Path(inputs.right_image))
    pair = plan_export(inputs, options, sizes, solution)
    written = write_export(pair, inputs, options, out_dir, sizes, load_image, progress=progress,
                           cancelled=cancelled)
    return ExportResult(pair, written)


__all__ = ["ExportInputs", "ExportOptions", "ExportRefused", "ExportResult", "plan_export", "check_output_dir",
           "write_export", "run_export", "refuse_writing_over_inputs", "solve_inputs", "chosen_method",
           "inputs_record", "protected_directories", "is_protected", "suspicious_points_text",
           "DEFAULT_NORMAL_CASE_METHOD", "LEFT_IMAGE", "RIGHT_IMAGE", "POINT_CSV", "PROJECT_FILE", "CONTROL_CSV"]
