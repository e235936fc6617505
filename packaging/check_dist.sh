#!/usr/bin/env bash
# Build the sdist and wheel from a clean checkout, check what the sdist holds, then install the
# wheel the ways people install Python applications and run the installed copy in each:
#
#   venv    a fresh venv (python -m venv; pip install WHEEL)
#   user    pip install --user into a throw-away HOME and PYTHONUSERBASE (no venv; sys.prefix has no data)
#   system  the distribution's Python (/usr/bin/python3) and its own pip, --root into a scratch folder:
#           the Debian layout <root>/usr/local/lib/python3.X/dist-packages, sys.prefix /usr
#   frozen  the PyInstaller onedir app made from the same wheel (build_frozen.sh --wheel; PyInstaller from
#           the registry into a throw-away venv under WORK/frozen)
#
# In each: `apdesk --version`, `apdesk solve <installed demo project> --json` (must report ok),
# `apdesk --demo --screenshot PNG` (offscreen Qt); the demo data must be the package data inside the
# installed package (apdesk/resources, found through importlib.resources), not a checkout's. For the pip
# installs also `apdesk-gui --version` and the window icon must load. A table of the results is printed at
# the end (and written to WORK/matrix.txt).
#
#   packaging/check_dist.sh [--ref REF] [--work DIR] [--only venv,user,system,frozen] [--tests]
#
#   --ref REF     commit to build (default HEAD); cloned into WORK/src (uncommitted work is not built)
#   --work DIR    scratch folder (default /tmp/apdesk-dist): WORK/dist holds the artefacts
#   --only LIST   run only these installs (default all four)
#   --tests       also run the test suite of the unpacked sdist against the venv install
#
# The dependencies are downloaded once into WORK/wheelhouse (pip download) and installed from there
# (--no-index), so the three installs take the same versions.  `build` goes into its own venv under
# WORK, never into the project's environment.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
ref=HEAD
work=/tmp/apdesk-dist
run_tests=0
only="venv,user,system,frozen"
python="${PYTHON:-python3.11}"
system_python="${SYSTEM_PYTHON:-/usr/bin/python3}"
while [ $# -gt 0 ]; do
    case "$1" in
        --ref) ref="$2"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --only) only="$2"; shift 2 ;;
        --tests) run_tests=1; shift ;;
        -h|--help) sed -n '2,29p' "$0"; exit 0 ;;
        *) echo "check_dist.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
mkdir -p "$work"
work="$(cd "$work" && pwd)"
case "$work" in "$repo"|"$repo"/*) echo "check_dist.sh: --work must be outside $repo" >&2; exit 2 ;; esac

src="$work/src"
rm -rf "$src" "$work/dist" "$work/venv" "$work/user" "$work/system" "$work/unpacked" "$work/matrix.txt" \
    "$work/frozen/dist" "$work/frozen/result.txt"
git clone --quiet --no-hardlinks "$repo" "$src"
git -C "$src" checkout --quiet --detach "$ref"
echo "== building $(git -C "$src" log --oneline -1)"
if [ ! -f "$src/MANIFEST.in" ] && [ -f "$src/packaging/MANIFEST.in.proposed" ]; then
    cp "$src/packaging/MANIFEST.in.proposed" "$src/MANIFEST.in"
    echo "== no MANIFEST.in in the checkout: using packaging/MANIFEST.in.proposed"
fi

if [ ! -x "$work/tools/bin/pyproject-build" ]; then
    "$python" -m venv "$work/tools"
    "$work/tools/bin/python" -m pip install --quiet build
fi
"$work/tools/bin/python" -m build --outdir "$work/dist" "$src" > "$work/build.log" 2>&1 \
    || { tail -30 "$work/build.log"; exit 1; }
# setuptools' "Package 'X' is absent from the packages configuration": data in a folder that is no listed
# package (it reaches the wheel only by a deprecated fallback; setup.py lists such folders as data packages)
if grep -q "is absent from the \`packages\` configuration" "$work/build.log"; then
    echo "== the build warns of a package missing from setup.py's packages:"
    grep "is absent from the" "$work/build.log" | sort -u; exit 1
fi
sdist="$(ls "$work"/dist/apdesk-*.tar.gz)"
wheel="$(ls "$work"/dist/apdesk-*.whl)"
echo "== $(basename "$sdist") $(du -h "$sdist" | cut -f1), $(basename "$wheel") $(du -h "$wheel" | cut -f1)"

# every tracked file of resources/ and tests/ must be in the sdist
missing="$(comm -23 <(git -C "$src" ls-files resources tests | sort) \
    <(tar tzf "$sdist" | sed 's#^[^/]*/##' | sort))"
if [ -n "$missing" ]; then
    echo "== sdist is missing tracked files:"; echo "$missing"; exit 1
fi
echo "== sdist holds all $(git -C "$src" ls-files resources tests | wc -l) tracked files of resources/ and tests/"

wheelhouse="$work/wheelhouse"
mkdir -p "$wheelhouse"
"$python" -m pip download --quiet --dest "$wheelhouse" "$wheel" > "$work/download.log" 2>&1 \
    || { tail -20 "$work/download.log"; exit 1; }
pip_offline=(--quiet --no-index --find-links "$wheelhouse" --no-warn-script-location)

export QT_QPA_PLATFORM="${QT_QPA_PLATFORM:-offscreen}"
unset APDESK_RESOURCES PYTHONPATH PYTHONUSERBASE

# check_installed NAME BIN_DIR PYTHON [VAR=VALUE...]: run the installed apdesk from a neutral folder
check_installed() {
    local name="$1" bin="$2" py="$3"; shift 3
    local out="$work/$name"
    mkdir -p "$out/cwd"
    (
        cd "$out/cwd"   # not the checkout: the installed copy must find its own demo data
        if [ $# -gt 0 ]; then export "$@"; fi
        "$bin/apdesk" --version > "$out/version.txt"
        grep -qx "apdesk $("$py" -c 'import apdesk; print(apdesk.__version__)')" "$out/version.txt"
        "$bin/apdesk-gui" --version > /dev/null
        "$py" - "$out" <<'PY'
import sys
from pathlib import Path
import apdesk
from apdesk.demo.resources import resources_dir
from apdesk.qt.app import ICON_PATH
package = Path(apdesk.__file__).resolve().parent
assert not (package.parent / "resources").is_dir(), f"{package.parent}/resources: not an installed copy"
data = resources_dir()
assert data.resolve() == package / "resources", f"demo data {data}: not the package data of {package}"
assert (data / "merton" / "PCV_data_LICENSE.txt").is_file(), "the photographs' licence is not beside them"
Path(sys.argv[1], "resources.txt").write_text(f"{data}\n")
assert ICON_PATH.is_file() and ICON_PATH.is_relative_to(package), ICON_PATH
PY
        demo="$(cat "$out/resources.txt")/demo.apdesk.json"
        "$bin/apdesk" solve "$demo" --json > "$out/solve.json"
        "$bin/apdesk" --demo --screenshot "$out/demo.png"
        "$py" - "$out" <<'PY'
import json, sys
from pathlib import Path
from PySide6.QtGui import QGuiApplication, QImage
from apdesk.qt.app import ICON_PATH, apply_icon
out = Path(sys.argv[1])
doc = json.loads((out / "solve.json").read_text())
assert doc["ok"] is True, doc.get("error") or doc
assert doc["points_used"] >= 8 and 0 <= doc["rms_epipolar_px"] < 5, doc
shot = QImage(str(out / "demo.png"))
assert not shot.isNull() and shot.width() >= 800, (shot.width(), shot.height())
app = QGuiApplication(sys.argv[:1])
assert apply_icon(app, ICON_PATH), f"icon {ICON_PATH} does not load"
(out / "result.txt").write_text(f"{doc['points_used']} points, rms {doc['rms_epipolar_px']:.3f} px, "
                                f"screenshot {shot.width()}x{shot.height()}\n")
PY
    )
}

# record NAME DETAIL: run check_installed, keep going on failure, remember the row
declare -a rows=()
failed=0
record() {
    local name="$1" detail="$2"; shift 2
    local rc
    set +e   # errexit is off inside an `if` condition: run the check in a subshell that sets it itself
    ( set -e; check_installed "$name" "$@" ) > "$work/$name.log" 2>&1
    rc=$?
    set -e
    if [ "$rc" = 0 ]; then
        rows+=("$name | ok | $detail | data: $(cat "$work/$name/resources.txt") | $(cat "$work/$name/result.txt")")
    else
        failed=1
        rows+=("$name | FAILED | $detail | $(tail -3 "$work/$name.log" | tr '\n' ' ')")
    fi
}

if [[ ",$only," == *,venv,* ]]; then
    "$python" -m venv "$work/venv"
    "$work/venv/bin/python" -m pip install "${pip_offline[@]}" "$wheel"
    record venv "python -m venv; pip install WHEEL" "$work/venv/bin" "$work/venv/bin/python"
fi

if [[ ",$only," == *,user,* ]]; then
    user_base="$work/user/base"
    mkdir -p "$work/user/home"
    HOME="$work/user/home" PYTHONUSERBASE="$user_base" \
        "$python" -m pip install "${pip_offline[@]}" --user --ignore-installed "$wheel"
    record user "pip install --user (PYTHONUSERBASE=$user_base)" "$user_base/bin" "$python" \
        HOME="$work/user/home" PYTHONUSERBASE="$user_base"
fi

if [[ ",$only," == *,system,* ]] && [ -x "$system_python" ]; then
    root="$work/system/root"
    "$system_python" -m pip install "${pip_offline[@]}" --root "$root" --ignore-installed \
        --break-system-packages "$wheel" > "$work/system-install.log" 2>&1 \
        || { tail -5 "$work/system-install.log"; exit 1; }
    sys_site="$(dirname "$(find "$root" -path '*-packages/apdesk/__init__.py' | head -1)")"
    sys_site="$(dirname "$sys_site")"
    sys_bin="$(dirname "$(find "$root" -path '*/bin/apdesk' | head -1)")"
    record system "$system_python ($("$system_python" -c 'import sys; print(sys.version.split()[0])')) pip --root" \
        "$sys_bin" "$system_python" PYTHONPATH="$sys_site"
elif [[ ",$only," == *,system,* ]]; then
    rows+=("system | skipped | no $system_python")
fi

# check_frozen: the bundle's own checks ran in build_frozen.sh (it found its bundled demo data); here the
# same solve / screenshot figures as the other rows, from a neutral folder
check_frozen() {
    local out="$work/frozen" app="$work/frozen/dist/apdesk/apdesk"
    "$here/build_frozen.sh" --wheel "$wheel" --find-links "$wheelhouse" --work "$out"
    local data="$out/dist/apdesk/_internal/apdesk/resources"
    mkdir -p "$out/cwd"
    (
        cd "$out/cwd"
        "$app" solve "$data/demo.apdesk.json" --json > "$out/solve.json"
        "$app" --demo --screenshot "$out/demo.png"
        test -f "$data/merton/PCV_data_LICENSE.txt"
    )
    echo "$data" > "$out/resources.txt"
    "$out/venv/bin/python" - "$out" <<'PY'
import json, sys
from pathlib import Path
from PySide6.QtGui import QGuiApplication, QImage
out = Path(sys.argv[1])
doc = json.loads((out / "solve.json").read_text())
assert doc["ok"] is True, doc.get("error") or doc
assert doc["points_used"] >= 8 and 0 <= doc["rms_epipolar_px"] < 5, doc
app = QGuiApplication(sys.argv[:1])
shot = QImage(str(out / "demo.png"))
assert not shot.isNull() and shot.width() >= 800, (shot.width(), shot.height())
(out / "result.txt").write_text(f"{doc['points_used']} points, rms {doc['rms_epipolar_px']:.3f} px, "
                                f"screenshot {shot.width()}x{shot.height()}")
PY
    echo ", bundle $(du -sm "$out/dist/apdesk" | cut -f1) MB" >> "$out/result.txt"
}

if [[ ",$only," == *,frozen,* ]]; then
    set +e
    ( set -e; check_frozen ) > "$work/frozen.log" 2>&1
    rc=$?
    set -e
    if [ "$rc" = 0 ]; then
        rows+=("frozen | ok | PyInstaller $("$work/frozen/venv/bin/pyinstaller" --version) onedir from the wheel | data: $(cat "$work/frozen/resources.txt") | $(cat "$work/frozen/result.txt")")
    else
        failed=1
        rows+=("frozen | FAILED | PyInstaller onedir | $(tail -3 "$work/frozen.log" | tr '\n' ' ')")
    fi
fi

if [ "$run_tests" = 1 ]; then
    mkdir -p "$work/unpacked"
    tar xzf "$sdist" -C "$work/unpacked"
    "$work/venv/bin/python" -m pip install --quiet "$wheel[test]"
    # run from the unpacked sdist with its apdesk/ hidden, so the tests exercise the installed wheel
    tree="$(ls -d "$work"/unpacked/apdesk-*)"
    mv "$tree/apdesk" "$tree/apdesk.src"
    (cd "$tree" && "$work/venv/bin/python" -m pytest -q -p no:cacheprovider -x tests) | tail -5
fi
{
    echo "install | result | how | demo data found in | solve / screenshot"
    printf '%s\n' "${rows[@]}"
} | tee "$work/matrix.txt"
if [ "$failed" = 1 ]; then echo "== check_dist FAILED (logs: $work/<install>.log)"; exit 1; fi
echo "== check_dist passed (screenshots: $work/<install>/demo.png)"
