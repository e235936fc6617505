#!/usr/bin/env bash
# Run the test suite with every dependency at the lowest version pyproject.toml declares.
#
#   packaging/check_lower_bounds.sh [--ref REF] [--work DIR] [--python PY] [-- PYTEST_ARGS...]
#
#   --ref REF      commit to test (default HEAD); cloned into WORK/src (uncommitted work is not tested)
#   --work DIR     scratch folder (default /tmp/apdesk-lower)
#   --python PY    interpreter of the test venv (default python3.11, the lowest requires-python)
#   PYTEST_ARGS    passed to pytest (default: the whole suite, -q)
#
# The requirements are read from pyproject.toml: the runtime dependencies and the `test` extra, as
# written (`numpy>=1.24`, ...). uv (installed from the registry into WORK/tools, never into the project's
# environment) resolves them with `--resolution lowest-direct`: each declared dependency at the lowest
# version its bound allows that has a wheel for PY, everything else at the newest version compatible with
# that. Then apdesk itself is installed editable without dependencies (as .ci/run does) and the suite runs
# offscreen. WORK/versions.txt is the table "requirement | installed"; WORK/pytest.log the run; exit code is
# pytest's. A lower bound is true when this passes: raise the bound in pyproject.toml when it does not.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
ref=HEAD
work=/tmp/apdesk-lower
python=python3.11
while [ $# -gt 0 ]; do
    case "$1" in
        --ref) ref="$2"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --python) python="$2"; shift 2 ;;
        --) shift; break ;;
        -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
        *) echo "check_lower_bounds.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
pytest_args=("$@")
if [ ${#pytest_args[@]} -eq 0 ]; then pytest_args=(-q); fi
if ! "$python" --version > /dev/null 2>&1; then
    echo "check_lower_bounds.sh: no interpreter '$python' (give one with --python PATH)" >&2; exit 2
fi
python="$("$python" -c 'import sys; print(sys.executable)')"   # uv gets a path: it never fetches an interpreter
mkdir -p "$work"
work="$(cd "$work" && pwd)"
case "$work" in "$repo"|"$repo"/*) echo "check_lower_bounds.sh: --work must be outside $repo" >&2; exit 2 ;; esac

src="$work/src"
rm -rf "$src" "$work/venv" "$work/versions.txt" "$work/pytest.log"
git clone --quiet --no-hardlinks "$repo" "$src"
git -C "$src" checkout --quiet --detach "$ref"
echo "== testing $(git -C "$src" log --oneline -1) at the declared lower bounds, $("$python" --version)"

if [ ! -x "$work/tools/bin/uv" ]; then
    python3.11 -m venv "$work/tools"   # its tomllib reads pyproject.toml
    "$work/tools/bin/python" -m pip install --quiet uv
fi
uv="$work/tools/bin/uv"
export SSL_CERT_FILE="${SSL_CERT_FILE:-/etc/ssl/certs/ca-certificates.crt}"
export UV_PYTHON_DOWNLOADS=never   # packages from the registry only

# the declared requirements, one a line (runtime + the test extra)
"$work/tools/bin/python" - "$src/pyproject.toml" > "$work/requirements.txt" <<'PY'
import sys, tomllib
project = tomllib.load(open(sys.argv[1], "rb"))["project"]
print("\n".join(project["dependencies"] + project["optional-dependencies"]["test"]))
PY

"$uv" venv --quiet --seed --python "$python" "$work/venv"   # --seed: pip (and setuptools below 3.12), as python -m venv
"$uv" pip install --quiet --python "$work/venv/bin/python" --resolution lowest-direct --only-binary :all: \
    -r "$work/requirements.txt"
"$uv" pip install --quiet --python "$work/venv/bin/python" --no-deps -e "$src"

# requirement | installed version
"$work/venv/bin/python" - "$work/requirements.txt" > "$work/versions.txt" <<'PY'
import re, sys
from importlib.metadata import version
print("requirement | installed")
for line in open(sys.argv[1]):
    requirement = line.strip()
    name = re.match(r"[A-Za-z0-9_.-]+", requirement).group(0)
    print(f"{requirement} | {version(name)}")
print(f"(numpy's dependants: pyqtgraph {version('pyqtgraph')}, dask {version('dask')})")
PY
cat "$work/versions.txt"

set +e
(cd "$src" && QT_QPA_PLATFORM=offscreen "$work/venv/bin/python" -m pytest -p no:cacheprovider "${pytest_args[@]}") \
    > "$work/pytest.log" 2>&1
rc=$?
set -e
tail -15 "$work/pytest.log"
echo "== pytest exit $rc (log: $work/pytest.log)"
exit "$rc"
