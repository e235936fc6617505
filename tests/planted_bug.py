"""Run ``apdesk`` in a real subprocess with a real defect planted in a function the command calls.

The module attribute is replaced before the command line is imported, so what the user sees is what a bug in
the shipped code would show: no mock of the error reporting itself.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def environment(**extra: str) -> dict[str, str]:
    """The test process's environment without a log-directory override, this tree first on the path."""
    env = dict(os.environ)
    env.pop("APDESK_LOG_DIR", None)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra)
    return env


def run_with_planted_bug(argv: list[str], env: dict[str, str], where: Path, module: str, function: str,
                         body: str = "return 1 / 0  # the planted bug") -> subprocess.CompletedProcess:
    """``apdesk ARGV`` in a subprocess where ``module.function`` is replaced by ``def function(*a, **k): BODY``."""
    script = where / "apdesk_with_a_bug.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        import {module} as planted_in

        def {function}(*args, **kwargs):
            {body}

        planted_in.{function} = {function}
        from apdesk.cli import main
        sys.exit(main({[str(a) for a in argv]!r}))
    """))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
