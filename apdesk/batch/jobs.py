"""What a batch is made of: one :class:`PairJob` per pair, the products asked for and their export options.

A batch makes ``apdesk export PROJECT``'s products (``normal``, ``anaglyph``, ``side-by-side``) and
``apdesk dense PROJECT``'s (``dense``) of every pair.

A batch input is a ``LIST.txt`` — one pair project (``*.apdesk.json``) per line, relative to the list; blank lines
and lines starting with ``#`` are skipped — or a block project (:func:`jobs_from_block`; any ``*.json`` input).
Every pair becomes the :class:`~apdesk.export.pipeline.ExportInputs` that ``apdesk export PROJECT`` builds for it
(:meth:`ExportInputs.from_project`) — of a block's pair, its ordinary pair project
(:func:`apdesk.project.block.pair_project`: exporting it is ``apdesk export`` of that pair saved as its own
project) — so a batch task and the single export read exactly the same inputs.

A pair that cannot even be read (a missing or broken project file) is still a job: it carries its error and fails
alone, reported with its code, while the others run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from apdesk.errors import ApdeskError
from apdesk.export.dense import DenseOptions
from apdesk.export.pipeline import ExportInputs, ExportOptions
from apdesk.io.project_file import load_document, load_project
from apdesk.io.reading import read_regular_file
from apdesk.project.block import pair_project
from apdesk.project.model import Project

#: The products a batch can make, in the order ``--products`` lists them.
PRODUCTS = ("normal", "anaglyph", "side-by-side", "dense")
#: What ``apdesk export PROJECT`` writes: the normal-case pair with its anaglyph.
DEFAULT_PRODUCTS = ("normal", "anaglyph")
#: Products this version cannot make (named in the refusal).
UNAVAILABLE_PRODUCTS: dict[str, str] = {}
#: The products ``apdesk export PROJECT`` makes (the others: ``apdesk dense PROJECT``).
EXPORT_PRODUCTS = ("normal", "anaglyph", "side-by-side")

PROJECT_SUFFIX = ".apdesk.json"


class BatchError(ApdeskError):
    """A batch cannot start: a bad list, a bad option, no pairs, an unreachable scheduler (exit 2)."""


@dataclass(frozen=True)
class PairJob:
    """One pair of a batch.

    Attributes
    ----------
    name : str
        The pair's name: its products go to ``DIR/<name>/`` (a project file's name without ``.apdesk.json``).
    source : str
        Where it came from, for messages (``"LIST.txt line 3"``).
    inputs : ExportInputs or None
        What the export reads; ``None`` when the pair could not be read (then ``error`` says why).
    error : ApdeskError or None
        Why the pair could not be read.
    """

    name: str
    source: str
    inputs: ExportInputs | None = None
    error: ApdeskError | None = None


def parse_products(text: str | Sequence[str] | None) -> tuple[str, ...]:
    """The products of ``"normal,anaglyph,side-by-side"`` (or a sequence), checked, in :data:`PRODUCTS` order.

    ``None`` or empty → :data:`DEFAULT_PRODUCTS`. Raises :class:`BatchError` ``bad_arguments`` for an unknown
    product and ``product_unavailable`` for one this version cannot make.
    """
    items = text.split(",") if isinstance(text, str) else list(text or ())
    items = [item.strip().lower() for item in items if item.strip()]
    if not items:
        return DEFAULT_PRODUCTS
    unknown = [item for item in items if item not in PRODUCTS]
    if unknown:
        available = [p for p in PRODUCTS if p not in UNAVAILABLE_PRODUCTS]  # offer only what is then accepted
        raise BatchError("bad_arguments", f"unknown product {unknown[0]!r}; choose from {', '.join(available)}")
    for item in items:
        if item in UNAVAILABLE_PRODUCTS:
            raise BatchError("product_unavailable", f"product {item!r}: {UNAVAILABLE_PRODUCTS[item]}")
    return tuple(p for p in PRODUCTS if p in items)


def export_options_for(products: Sequence[str], protected_dirs: Sequence[Path] = ()) -> ExportOptions | None:
    """The :class:`ExportOptions` of ``apdesk export`` that make ``products`` (``None``: no export product asked).

    ``normal`` (the two normal-case images), ``anaglyph`` and ``side-by-side`` (``--side-by-side``) each write
    their files only, every one byte for byte that of ``apdesk export PROJECT [--side-by-side]``, with
    ``normal_case.json`` (the homographies) always. ``normal,anaglyph`` (the default) is exactly ``apdesk export
    PROJECT``. Every other option is ``apdesk export``'s default.
    """
    if not any(p in EXPORT_PRODUCTS for p in products):
        return None
    return ExportOptions(with_side_by_side="side-by-side" in products, protected_dirs=tuple(protected_dirs),
                         with_normal="normal" in products, with_anaglyph="anaglyph" in products)


def dense_options_for(products: Sequence[str], protected_dirs: Sequence[Path] = ()) -> DenseOptions | None:
    """The :class:`~apdesk.export.dense.DenseOptions` of ``apdesk dense PROJECT`` (its defaults) when ``dense``
    is asked for, else ``None``."""
    if "dense" not in products:
        return None
    return DenseOptions(protected_dirs=tuple(protected_dirs))


def pair_name(project_path: Path) -> str:
    """``s1_p01__s1_p02`` for ``.../s1_p01__s1_p02.apdesk.json`` (else the name without its last suffix)."""
    name = Path(project_path).name
    if name.lower().endswith(PROJECT_SUFFIX):
        return name[: -len(PROJECT_SUFFIX)]
    return Path(name).stem or name


def job_of_project(path: Path, source: str) -> PairJob:
    """The job of one pair project file: its export inputs, or the error that keeps it from being read."""
    name = pair_name(path)
    try:
        project = load_project(path)
    except ApdeskError as exc:
        return PairJob(name, source, error=exc)
    return _job_of_loaded_project(project, name, source)


def _job_of_loaded_project(project: Project, name: str, source: str) -> PairJob:
    try:
        return PairJob(name, source, ExportInputs.from_project(project))
    except ApdeskError as exc:
        return PairJob(name, source, error=exc)


def jobs_from_list(list_path: str | os.PathLike) -> list[PairJob]:
    """The jobs of a ``LIST.txt``: one pair project per line, relative to the list's folder.

    Raises :class:`BatchError` when the list cannot be read, names no project, or names two projects of the same
    name (their products would go to one folder). A project that cannot be read is a failed job, not an error of
    the list.
    """
    list_path = Path(list_path)
    raw, _status = read_regular_file(list_path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise BatchError("bad_encoding", f"{list_path}: not UTF-8 text") from None
    jobs = []
    for number, line in enumerate(text.splitlines(), start=1):
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        path = Path(entry).expanduser()
        if not path.is_absolute():
            path = list_path.absolute().parent / path
        jobs.append(job_of_project(path, f"{list_path.name} line {number}"))
    if not jobs:
        raise BatchError("empty_list", f"{list_path}: names no pair project (one .apdesk.json per line)")
    check_unique_names(jobs)
    return jobs


def check_unique_names(jobs: Sequence[PairJob]) -> None:
    """Refuse two pairs of one name (their products would share ``DIR/<name>/``): :class:`BatchError`."""
    seen: dict[str, PairJob] = {}
    for job in jobs:
        if job.name in seen:
            raise BatchError("duplicate_pair_name", f"{seen[job.name].source} and {job.source} are both named "
                                                    f"{job.name!r}; their products would go to one folder")
        seen[job.name] = job


def block_pair_name(left: str, right: str) -> str:
    """``s1_p01__s1_p02``: a block pair's folder name from its image ids (path separators made ``_``)."""
    name = f"{left}__{right}"
    for sep in ("/", "\\", "\0"):
        name = name.replace(sep, "_")
    return name


def jobs_from_block(block_path: str | os.PathLike) -> list[PairJob]:
    """The jobs of a block project: one per pair of the block, in the block's order, named by
    :func:`block_pair_name`. A pair project (format version 1) given here is one job, named as in a
    ``LIST.txt`` (:func:`pair_name`: the file name without ``.apdesk.json``) with the inputs ``apdesk export`` of
    that file reads.

    Raises the block's :class:`~apdesk.io.errors.FormatError` when the file cannot be read, and
    :class:`BatchError` ``no_pairs`` when it lists no pair. A pair whose project cannot be made is a failed job.
    """
    block_path = Path(block_path)
    document = load_document(block_path)
    if isinstance(document, Project):
        return [_job_of_loaded_project(document, pair_name(block_path), block_path.name)]
    block = document
    keys = block.pair_keys
    if not keys:
        raise BatchError("no_pairs", f"{block_path}: the block lists no pair to orient")
    jobs = []
    for number, key in enumerate(keys, start=1):
        name, source = block_pair_name(*key), f"{block_path.name} pair {number}"
        try:
            jobs.append(PairJob(name, source, ExportInputs.from_project(pair_project(block, key))))
        except ApdeskError as exc:
            jobs.append(PairJob(name, source, error=exc))
    check_unique_names(jobs)
    return jobs


def is_project_file(path: Path) -> bool:
    """A project (pair or block) rather than a list: the name ends with ``.json``."""
    return Path(path).name.lower().endswith(".json")


def read_batch_input(path: str | os.PathLike) -> list[PairJob]:
    """The jobs of a batch input: a block project (``*.json``, :func:`jobs_from_block`) or a ``LIST.txt``."""
    path = Path(path)
    return jobs_from_block(path) if is_project_file(path) else jobs_from_list(path)


__all__ = ["PRODUCTS", "DEFAULT_PRODUCTS", "EXPORT_PRODUCTS", "BatchError", "PairJob", "parse_products",
           "export_options_for", "dense_options_for",
           "pair_name", "job_of_project", "jobs_from_list", "jobs_from_block", "block_pair_name", "check_unique_names",
           "read_batch_input"]
