"""The rendered strip as one block project: ``resources/strip/strip.apdesk.json`` (project format version 2).

Run from a checkout after ``python -m apdesk.demo.build_strip``::

    python -m apdesk.demo.strip_block [--strip resources/strip]

reads what the strip builder wrote into the folder —

``observations.csv``
    every measurement of the strip (``id,image,x,y,X,Y,Z``): a point id is one object point, measured in every
    photograph it falls into;
``pairs.json``
    the pairs to orient (consecutive photographs) and the basic points G0..G3 of each;
``<left>__<right>.apdesk.json``
    the pair projects (their settings, e.g. the title, become the pairs' settings);

— and writes ``strip.apdesk.json``: the photographs (ids = file stems), every measurement, the pairs in the order of
``pairs.json``. The block's basic points are the first pair's; every other pair names its own where they differ
(``pairs[].basic``), so each pair of the block is its pair project point for point
(:func:`apdesk.project.block.pair_project`; the block adds the points measured in one of the two photographs only,
which no solve uses). The true object coordinates (``X,Y,Z``) are ground truth, not control: they are left out.
Deterministic; nothing here runs on import.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from apdesk.io.project_file import load_project, save_block
from apdesk.project.block import Block, BlockImage, BlockPair, BlockPoint, block_default_roles
from apdesk.project.model import BASIC_ROLES

#: Where the bundled strip lives in a checkout.
DEFAULT_STRIP = Path(__file__).resolve().parents[2] / "resources" / "strip"
BLOCK_NAME = "strip.apdesk.json"


def _stem(name: str) -> str:
    return Path(name).stem


def strip_block(strip: Path) -> Block:
    """The block of the strip in folder ``strip`` (see the module docstring); ``block.path`` is its file there."""
    strip = Path(strip).absolute()
    pairs = json.loads((strip / "pairs.json").read_text(encoding="utf-8"))["pairs"]
    block = Block(path=strip / BLOCK_NAME)
    measured: dict[str, dict[str, tuple[float, float]]] = {}
    images: list[str] = []
    with open(strip / "observations.csv", newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if row["image"] not in images:
                images.append(row["image"])
            measured.setdefault(row["id"], {})[_stem(row["image"])] = (float(row["x"]), float(row["y"]))
    for name in sorted(images):
        block.add_image(BlockImage(_stem(name), strip / name))
    first = pairs[0]["basic_points"]
    role_of = {pid: role for role, pid in first.items()}
    for pid in sorted(measured):
        block.add_point(BlockPoint(pid, role_of.get(pid), measured[pid]))
    for entry in pairs:
        key = (_stem(entry["left"]), _stem(entry["right"]))
        defaults = block_default_roles(block, key)
        basic = {role: entry["basic_points"].get(role) for role in BASIC_ROLES
                 if defaults.get(role) != entry["basic_points"].get(role)}
        own = strip / f"{entry['name']}.apdesk.json"
        settings = load_project(own).settings if own.is_file() else {}
        block.add_pair(BlockPair(key[0], key[1], basic, settings))
    block.settings = {"title": "Rendered strip (synthetic): every measurement of the photographs, one block"}
    return block


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--strip", type=Path, default=DEFAULT_STRIP, help="the strip folder (default: %(default)s)")
    args = parser.parse_args(argv)
    block = strip_block(args.strip)
    save_block(block, block.path, replace_changed=True)
    print(f"wrote {block.path}: {len(block.images)} photographs, {len(block)} points, {len(block.pairs)} pairs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
