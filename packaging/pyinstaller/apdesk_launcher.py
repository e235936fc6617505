"""Entry script of the frozen apdesk (PyInstaller): the same as the ``apdesk`` console script."""

import multiprocessing
import sys

from apdesk.cli import main

if __name__ == "__main__":
    multiprocessing.freeze_support()  # harmless when unused; required if a worker process is ever spawned
    sys.exit(main())
