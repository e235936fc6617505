"""The desktop workspace. Every PySide6 / pyqtgraph import of apdesk lives here."""
