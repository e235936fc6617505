"""``python -m apdesk`` — same as the ``apdesk`` command."""

import sys

from apdesk.cli import main

if __name__ == "__main__":
    sys.exit(main())
