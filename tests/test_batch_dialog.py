"""Tools ▸ Batch products…: the engine of ``apdesk batch`` behind a dialog — the same files, the same counts, Cancel.

The dialog is opened from the main window's Tools menu and driven by its own buttons; the batch runs on a real
local cluster of 2 worker processes.
"""

from __future__ import annotations

import pytest

from batch_strip import BROKEN, assert_same_files, good_pair_names, hidden_files, strip_with_references

from apdesk.errors import ApdeskError

pytestmark = pytest.mark.gui


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    return strip_with_references(tmp_path_factory)


def _open_dialog(make_main_window, list_path, out):
    window = make_main_window()
    tools = next(a.menu() for a in window.menuBar().actions() if a.text() == "&Tools")
    entry = next(a for a in tools.actions() if a.text() == "&Batch products…")
    entry.trigger()
    dialog = window._batch_dialog
    assert dialog.isVisible()
    dialog.source_edit.setText(str(list_path))
    dialog.out_edit.setText(str(out))
    dialog.workers_spin.setValue(2)
    return dialog


def test_the_dialog_runs_the_batch_and_shows_each_pairs_status(make_main_window, qtbot, strip, tmp_path):
    list_path, references = strip
    out = tmp_path / "products"
    dialog = _open_dialog(make_main_window, list_path, out)
    dialog.start_button.click()
    assert dialog.running and not dialog.start_button.isEnabled() and dialog.cancel_button.isEnabled()
    qtbot.waitUntil(lambda: dialog.report is not None, timeout=120_000)
    assert not dialog.running and dialog.start_button.isEnabled()
    assert dialog.progress_bar.maximum() == 8 and dialog.progress_bar.value() == 8
    rows = {dialog.table.item(r, 0).text(): (dialog.table.item(r, 1).text(), dialog.table.item(r, 2).text())
            for r in range(dialog.table.rowCount())}
    assert [rows[n][0] for n in good_pair_names()] == ["done"] * 6
    for name, code in BROKEN.items():
        assert rows[name][0] == "failed" and rows[name][1].startswith(code)
    assert "2 pair(s) failed" in dialog.status_label.text() and "6/8 done" in dialog.status_label.text()
    # the terminal's counts: done / failed / remaining and the rate
    assert "2 failed, 0 remaining" in dialog.status_label.text() and "pairs/min" in dialog.status_label.text()
    for name in good_pair_names():
        assert_same_files(references / name, out / name)
    dialog.grab().save(str(tmp_path / "batch-dialog.png"))


def test_cancel_stops_the_batch_and_leaves_no_partial_pair(make_main_window, qtbot, strip, tmp_path, monkeypatch):
    list_path, references = strip
    monkeypatch.setenv("APDESK_TEST_COMMIT_DELAY", "0.3")  # the workers (spawned now) pause at every write step
    out = tmp_path / "products"
    dialog = _open_dialog(make_main_window, list_path, out)
    dialog.start_button.click()
    qtbot.waitUntil(lambda: any(p.name.startswith(".") for p in out.rglob("*")), timeout=120_000)  # mid-export
    dialog.cancel_button.click()
    qtbot.waitUntil(lambda: dialog.report is not None, timeout=120_000)
    report = dialog.report
    assert report.cancelled and "Cancelled" in dialog.status_label.text()
    assert hidden_files(out) == []
    for name in good_pair_names():
        if (out / name).exists():
            assert_same_files(references / name, out / name)
    assert report.count("done") < 6


def test_the_dense_box_asks_for_the_dense_products(make_main_window, tmp_path):
    dialog = _open_dialog(make_main_window, tmp_path / "LIST.txt", tmp_path / "out")
    assert "dense" not in dialog.settings().products
    dialog.dense_box.click()
    assert dialog.settings().products == ("normal", "anaglyph", "dense")


def _open_from_window(window):
    window.act_batch.trigger()
    return window._batch_dialog


def test_the_bundled_strip_gets_an_output_folder_the_batch_accepts(make_main_window):
    """The bundled strip block opened: the input is that block and the proposed output lies outside apdesk's
    bundled data — the engine's guard accepts it, as it refuses ``resources/strip/batch``."""
    from pathlib import Path

    from apdesk.batch.engine import run_batch
    from apdesk.demo.resources import resources_dir
    from apdesk.export.pipeline import is_protected

    block = resources_dir() / "strip" / "strip.apdesk.json"
    window = make_main_window()
    assert window.open_project(block, interactive=False)
    dialog = _open_from_window(window)
    assert Path(dialog.source_edit.text()) == block.resolve()
    out = Path(dialog.out_edit.text())
    assert not is_protected(out) and out.name == "strip-batch"
    assert run_batch([], out, dialog.settings()).ok  # the batch's own guard lets it write there
    with pytest.raises(ApdeskError) as refused:
        run_batch([], block.parent / "batch", dialog.settings())
    assert refused.value.code == "protected_output"


def test_the_dialog_follows_the_project_the_window_opens(make_main_window, tmp_path):
    """Opened on one project, then the window opens another: the dialog's input is the new one, with ``batch``
    beside it proposed; switching back follows again."""
    import shutil
    from pathlib import Path

    from apdesk.demo.resources import resources_dir

    folder = tmp_path / "mine"
    shutil.copytree(resources_dir() / "strip", folder)
    first, second = (folder / f"{name}.apdesk.json" for name in good_pair_names()[:2])
    window = make_main_window()
    assert window.open_project(first, interactive=False)
    dialog = _open_from_window(window)
    assert Path(dialog.source_edit.text()) == first.resolve()
    assert window.open_project(second, interactive=False)
    assert Path(dialog.source_edit.text()) == second.resolve()
    assert Path(dialog.out_edit.text()) == second.resolve().parent / "batch"
    assert window.open_project(folder / "strip.apdesk.json", interactive=False)
    assert Path(dialog.source_edit.text()) == (folder / "strip.apdesk.json").resolve()
    dialog.grab().save(str(tmp_path / "batch-dialog-follows.png"))
