"""Tools ▸ Batch products…: the engine of ``apdesk batch`` behind a dialog — the same files, the same counts, Cancel.

The dialog is opened from the main window's Tools menu and driven by its own buttons; the batch runs on a real
local cluster of 2 worker processes.
"""

from __future__ import annotations

import pytest

from batch_strip import BROKEN, assert_same_files, good_pair_names, hidden_files, strip_with_references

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
