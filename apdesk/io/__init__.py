"""Files: project JSON, point CSV, image loading. No Qt.

Modules
-------
points_csv
    ``read_points_csv`` / ``write_points_csv``: the hand-editable point list.
project_file
    ``load_project`` / ``save_project``: the versioned project JSON.
images
    ``load_image`` / ``image_size``: pixels via OpenCV / tifffile, sizes from the header.

Every reader raises :class:`FormatError` (images: its subclass :class:`ImageError`)
with a ``code`` and a message naming the line, and reads regular files only; every writer
is atomic, and a project save that would overwrite another writer's work raises the
subclass :class:`ConcurrentWriteError` instead.
"""

from apdesk.io.errors import ConcurrentWriteError, FormatError, ImageError
from apdesk.io.images import image_size, load_image
from apdesk.io.points_csv import read_points_csv, write_points_csv
from apdesk.io.project_file import load_project, save_project

__all__ = ["ConcurrentWriteError", "FormatError", "ImageError", "image_size", "load_image", "load_project",
           "read_points_csv", "save_project", "write_points_csv"]
