"""Render the application icon (apdesk/qt/icons/apdesk.svg) as PNGs in the usual sizes.

    QT_QPA_PLATFORM=offscreen python packaging/make_icons.py

writes ``apdesk/qt/icons/apdesk-<N>.png`` for N in ICON_SIZES (freedesktop hicolor sizes,
Windows/macOS icon sizes up to 256).  The PNGs are committed; re-run after editing the SVG.
"""

from __future__ import annotations

import sys
from pathlib import Path

ICON_DIR = Path(__file__).resolve().parents[1] / "apdesk" / "qt" / "icons"
ICON_SIZES = (16, 22, 24, 32, 48, 64, 128, 256)


def render_icons(svg: Path = ICON_DIR / "apdesk.svg", out_dir: Path = ICON_DIR,
                 sizes: tuple[int, ...] = ICON_SIZES) -> list[Path]:
    """Render ``svg`` at each size (transparent background, antialiased) into ``out_dir``."""
    from PySide6.QtCore import Qt
    from PySide6.QtGui import QGuiApplication, QImage, QPainter
    from PySide6.QtSvg import QSvgRenderer

    _app = QGuiApplication.instance() or QGuiApplication(sys.argv[:1])
    renderer = QSvgRenderer(str(svg))
    if not renderer.isValid():
        raise SystemExit(f"make_icons.py: {svg} is not a valid SVG")
    written = []
    for size in sizes:
        image = QImage(size, size, QImage.Format.Format_ARGB32)
        image.fill(Qt.GlobalColor.transparent)
        painter = QPainter(image)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
        renderer.render(painter)
        painter.end()
        path = out_dir / f"apdesk-{size}.png"
        if not image.save(str(path), "PNG"):
            raise SystemExit(f"make_icons.py: cannot write {path}")
        written.append(path)
    return written


if __name__ == "__main__":
    for path in render_icons():
        print(path)
