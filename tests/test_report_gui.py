"""File ▸ Export report…: the window writes the same report as ``apdesk report``."""

from __future__ import annotations

import pytest

from apdesk.cli import main
from apdesk.demo.resources import paper_project_path


@pytest.fixture
def paper_window(make_main_window):
    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    assert win.open_project(paper_project_path(), interactive=False)
    assert wait_until_ready(win, 30)
    return win


def _file_menu_action(win, text: str):
    menu = next(a.menu() for a in win.menuBar().actions() if a.text().replace("&", "") == "File")
    return next(a for a in menu.actions() if a.text().replace("&", "") == text)


def test_file_export_report_writes_the_cli_s_report(paper_window, tmp_path, monkeypatch):
    target = tmp_path / "window.html"
    monkeypatch.setattr("apdesk.qt.report_action.QFileDialog.getSaveFileName",
                        lambda *a, **k: (str(target), "HTML page, self-contained (*.html)"))
    _file_menu_action(paper_window, "Export report…").trigger()
    assert target.is_file()
    cli = tmp_path / "cli.html"
    assert main(["report", str(paper_window.project.path), "--out", str(cli)]) == 0
    assert target.read_bytes() == cli.read_bytes()  # one path: the same document, byte for byte


def test_file_export_report_says_why_it_cannot(paper_window, tmp_path, monkeypatch):
    said = []
    monkeypatch.setattr("apdesk.qt.report_action.QFileDialog.getSaveFileName",
                        lambda *a, **k: (str(tmp_path / "missing" / "r.pdf"), ""))
    monkeypatch.setattr("apdesk.qt.report_action.QMessageBox.warning", lambda _w, _t, text: said.append(text))
    _file_menu_action(paper_window, "Export report…").trigger()
    assert len(said) == 1 and "does not exist" in said[0]
    assert not (tmp_path / "missing").exists()


def test_the_report_is_never_written_into_the_bundled_demo_data(paper_window, tmp_path, monkeypatch, capsys):
    """The new-user run wrote resources/demo.pdf from File ▸ Export report… (the export refuses that folder)."""
    documents = tmp_path / "Documents"
    documents.mkdir()
    monkeypatch.setattr("apdesk.qt.report_action.documents_dir", lambda: documents)
    proposed, said = [], []

    def ask(_window, _title, base, _filters):
        proposed.append(base)
        return str(paper_project_path().parent / "inside.html"), ""  # the operator insists on the demo folder

    monkeypatch.setattr("apdesk.qt.report_action.QFileDialog.getSaveFileName", ask)
    monkeypatch.setattr("apdesk.qt.report_action.QMessageBox.warning", lambda _w, _t, text: said.append(text))
    _file_menu_action(paper_window, "Export report…").trigger()
    assert proposed == [str(documents / "paper.pdf")]  # proposed outside the bundled data
    assert len(said) == 1 and "never written into" in said[0]
    assert not (paper_project_path().parent / "inside.html").exists()
    out = paper_project_path().parent / "cli.html"
    assert main(["report", str(paper_project_path()), "--out", str(out)]) == 2  # the CLI alike
    assert "never written into" in capsys.readouterr().err and not out.exists()
