"""The scanner resolution of a project: typed as µm or dpi, shown as mm under the cursor.

The resolution is display only (the solve works in pixels): two project settings,
``pixel_size_um`` and ``scan_dpi``, set together as one undo step. :class:`ScannerResolution`
is the main window's part for it (a mixin: it uses ``project``, ``undo_stack``,
``scanner_label`` and ``show_message`` of the window).
"""

from __future__ import annotations

import math

from PySide6.QtWidgets import QInputDialog

from apdesk.commands.document import SetSettingCommand

#: Project settings of the scanner resolution (display only: coordinates in mm).
SCANNER_KEYS = ("pixel_size_um", "scan_dpi")


def format_scalar(value: float) -> str:
    """A setting value without trailing zeros (``12.5``, ``2400``)."""
    return f"{float(value):.6g}"


def scanner_resolution_from_text(text: str) -> tuple[str, float] | None:
    """Parse the scanner resolution typed by the operator.

    ``"12.5"``, ``"12.5 µm"``, ``"12.5 um"`` → ``("pixel_size_um", 12.5)``;
    ``"2400 dpi"`` → ``("scan_dpi", 2400.0)``; ``""`` → ``None`` (no resolution).

    Raises
    ------
    ValueError
        With a message naming the problem (not a number, not positive, unknown unit).
    """
    t = text.strip().lower().replace(",", ".")
    if not t:
        return None
    key = "pixel_size_um"
    for unit, unit_key in (("dpi", "scan_dpi"), ("µm", "pixel_size_um"), ("um", "pixel_size_um"),
                           ("μm", "pixel_size_um")):
        if t.endswith(unit):
            t, key = t[: -len(unit)].strip(), unit_key
            break
    try:
        value = float(t)
    except ValueError:
        raise ValueError(f"{text.strip()!r} is not a number of µm or dpi") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text.strip()!r}: the resolution must be a positive number")
    return key, value


def pixel_size_mm_of(settings: dict) -> float | None:
    """The scanner's pixel size in mm from project settings, ``None`` when not set."""
    um = settings.get("pixel_size_um")
    dpi = settings.get("scan_dpi")
    if isinstance(um, (int, float)) and math.isfinite(um) and um > 0:
        return float(um) / 1000.0
    if isinstance(dpi, (int, float)) and math.isfinite(dpi) and dpi > 0:
        return 25.4 / float(dpi)
    return None


class ScannerResolution:
    """View ▸ Scanner resolution…: the dialog, the undoable setting and the status-bar label."""

    def pixel_size_mm(self) -> float | None:
        """The scanner's pixel size in mm from the project settings, ``None`` when not set."""
        return pixel_size_mm_of(self.project.settings)

    def update_scanner_label(self) -> None:
        um = self.project.settings.get("pixel_size_um")
        dpi = self.project.settings.get("scan_dpi")
        if self.pixel_size_mm() is None:
            self.scanner_label.setText("")
        elif isinstance(um, (int, float)) and um > 0:
            self.scanner_label.setText(f"scan {format_scalar(um)} µm/px")
        else:
            self.scanner_label.setText(f"scan {format_scalar(dpi)} dpi")

    def scanner_resolution_dialog(self) -> None:
        """Ask for the pixel size (µm) or the scan resolution (dpi); one undo step."""
        current = ""
        if isinstance(self.project.settings.get("pixel_size_um"), (int, float)):
            current = f"{format_scalar(self.project.settings['pixel_size_um'])} µm"
        elif isinstance(self.project.settings.get("scan_dpi"), (int, float)):
            current = f"{format_scalar(self.project.settings['scan_dpi'])} dpi"
        text, ok = QInputDialog.getText(
            self, "Scanner resolution",
            "Pixel size in µm (e.g. 12.5) or scan resolution in dpi (e.g. 2400 dpi).\n"
            "Empty: none. Only the display uses it (coordinates in mm); the solve works in pixels.",
            text=current)
        if ok:
            self.set_scanner_resolution(text)

    def set_scanner_resolution(self, text: str) -> bool:
        """Set the scanner resolution from ``"12.5 µm"`` / ``"2400 dpi"`` / ``""`` (undoable)."""
        try:
            parsed = scanner_resolution_from_text(text)
        except ValueError as exc:
            self.show_message(f"Scanner resolution not changed: {exc}")
            return False
        values = dict.fromkeys(SCANNER_KEYS)
        if parsed is not None:
            values[parsed[0]] = parsed[1]
        if all(self.project.settings.get(k) == v for k, v in values.items()):
            return True
        self.undo_stack.beginMacro("Scanner resolution: " + (text.strip() or "none"))
        for key, value in values.items():
            if self.project.settings.get(key) != value:
                self.undo_stack.push(SetSettingCommand(self.project, key, value))
        self.undo_stack.endMacro()
        return True
