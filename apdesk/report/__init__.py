"""Reports a student can hand in: the paper's section 4 (or the single-photo orientation) for a project.

Qt-free: :mod:`apdesk.report.document` (the model), :mod:`apdesk.report.stereo` (items a–i),
:mod:`apdesk.report.figures` (OpenCV drawings), :mod:`apdesk.report.html` (one self-contained page) and
:mod:`apdesk.report.writing` (the file). The one exception is :mod:`apdesk.report.pdf`, which lays the
same page out with Qt's own PDF writer; it is imported only when a ``.pdf`` is asked for.
"""
