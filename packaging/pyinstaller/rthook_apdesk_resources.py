"""PyInstaller runtime hook: point apdesk at the demo data bundled next to the frozen code.

The spec copies ``resources/`` into the bundle (``sys._MEIPASS/resources``); apdesk finds
its demo data through the ``APDESK_RESOURCES`` variable first (apdesk/demo/resources.py).
A value the user already set wins, so a different data folder can still be chosen.
"""

import os
import sys

_bundled = os.path.join(getattr(sys, "_MEIPASS", os.path.dirname(sys.executable)), "resources")
if os.path.isfile(os.path.join(_bundled, "demo.apdesk.json")):
    os.environ.setdefault("APDESK_RESOURCES", _bundled)
