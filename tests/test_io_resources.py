"""The bundled demo data: present, small, attributed, loadable, and what the builder makes."""

from __future__ import annotations


import pytest

from apdesk.demo import build_demo
from apdesk.demo.resources import (demo_project_path, merton_points_csv_path, merton_project_path,
                                   paper_project_path, resources_dir)
from apdesk.io.images import image_size
from apdesk.io.points_csv import read_points_csv
from apdesk.io.project_file import load_project


def test_resources_are_small_and_the_photographs_keep_their_licence():
    root = resources_dir()
    total = sum(f.stat().st_size for f in root.rglob("*") if f.is_file())
    assert total < 3_000_000
    merton = root / "merton"
    assert "Creative Commons Attribution 3.0" in (merton / "PCV_data_LICENSE.txt").read_text()
    attribution = (merton / "ATTRIBUTION.md").read_text(encoding="utf-8")
    for needle in ("Solem", "CC BY 3.0", "Visual Geometry"):
        assert needle in attribution


@pytest.mark.parametrize("path_fn, size, n_points", [
    (demo_project_path, (1024, 768), 50),
    (merton_project_path, (1024, 768), 50),
    (paper_project_path, (build_demo.PAPER_IMAGE_SIZE,) * 2, 14),
])
def test_demo_projects_load_with_their_images(path_fn, size, n_points):
    project = load_project(path_fn())
    assert len(project) == n_points
    for side in ("left", "right"):
        assert project.images[side].is_file()
        assert image_size(project.images[side]) == size
    for p in project.points:  # every point lies inside both images
        for xy in (p.left, p.right):
            assert -0.5 <= xy[0] <= size[0] - 0.5 and -0.5 <= xy[1] <= size[1] - 0.5


def test_demo_project_is_the_merton_pair():
    demo, merton = load_project(demo_project_path()), load_project(merton_project_path())
    assert demo.points == merton.points and demo.images == merton.images
    assert read_points_csv(merton_points_csv_path()) == merton.points


def test_resources_dir_honours_the_environment_variable(tmp_path, monkeypatch):
    (tmp_path / "demo.apdesk.json").write_text("{}")
    monkeypatch.setenv("APDESK_RESOURCES", str(tmp_path))
    assert resources_dir() == tmp_path


@pytest.mark.skipif(not (build_demo.DEFAULT_MERTON_SOURCE / "2D").is_dir(), reason="VGG source data not here")
def test_merton_points_are_what_the_builder_selects():
    assert build_demo.merton_points() == read_points_csv(merton_points_csv_path())
    basic = [p for p in build_demo.merton_points() if p.role]
    assert [p.id for p in basic] == [f"M{r}" for r in build_demo.MERTON_BASIC_ROWS.values()]


@pytest.mark.skipif(not (build_demo.DEFAULT_MERTON_SOURCE / "2D").is_dir(), reason="VGG source data not here")
def test_merton_g3_is_well_off_the_plane_of_g0_g1_g2_in_vgg_reconstruction():
    import numpy as np

    rows, _xl, _xr, X, _err = build_demo._merton_tables(build_demo.DEFAULT_MERTON_SOURCE)
    at = {int(r): i for i, r in enumerate(rows)}
    G = np.array([X[at[build_demo.MERTON_BASIC_ROWS[r]]] for r in ("G0", "G1", "G2", "G3")])
    normal = np.cross(G[1] - G[0], G[2] - G[0])
    size = np.sqrt(np.linalg.norm(normal))  # √(2 · triangle area)
    height = abs(normal @ (G[3] - G[0])) / np.linalg.norm(normal)
    assert height / size > 0.5
