#!/usr/bin/env bash
# Build the frozen (PyInstaller, onedir) apdesk from a clean checkout, then smoke-test it.
#
#   packaging/build_frozen.sh [--ref REF] [--src DIR] [--work DIR] [--no-test]
#
#   --ref REF   commit to build (default HEAD of the repository this script lives in); it is
#               cloned into WORK/src, so uncommitted changes are NOT in the build
#   --src DIR   build this tree instead of a fresh clone (it gets build/ and *.egg-info from pip)
#   --work DIR  scratch folder (default /tmp/apdesk-frozen); holds the build venv, PyInstaller's
#               work files and the result WORK/dist/apdesk/apdesk
#   --no-test   skip the smoke test
#
# PyInstaller is installed into a venv under WORK, never into the project's environment.
# Needs: python3.11 (or $PYTHON), git, network access to PyPI (or a filled pip cache).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
ref=HEAD
src=""
work=/tmp/apdesk-frozen
run_test=1
python="${PYTHON:-python3.11}"

while [ $# -gt 0 ]; do
    case "$1" in
        --ref) ref="$2"; shift 2 ;;
        --src) src="$(cd "$2" && pwd)"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --no-test) run_test=0; shift ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) echo "build_frozen.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

mkdir -p "$work"
work="$(cd "$work" && pwd)"
case "$work" in "$repo"|"$repo"/*)
    echo "build_frozen.sh: --work must be outside the repository ($repo)" >&2; exit 2 ;;
esac

if [ -z "$src" ]; then
    src="$work/src"
    rm -rf "$src"
    git clone --quiet --no-hardlinks "$repo" "$src"
    git -C "$src" checkout --quiet --detach "$ref"
    echo "== building $(git -C "$src" log --oneline -1)"
fi

venv="$work/venv"
if [ ! -x "$venv/bin/pyinstaller" ]; then
    "$python" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --upgrade pip
    "$venv/bin/python" -m pip install --quiet "pyinstaller>=6.10"
fi
# a regular (non-editable) install, so the analysis sees exactly what a user's install holds
"$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$src"
"$venv/bin/python" -m pip install --quiet "$src"

rm -rf "$work/dist" "$work/build"
"$venv/bin/pyinstaller" --noconfirm --log-level WARN \
    --distpath "$work/dist" --workpath "$work/build" \
    "$src/packaging/pyinstaller/apdesk.spec"

app="$work/dist/apdesk/apdesk"
echo "== built $app ($(du -sh "$work/dist/apdesk" | cut -f1))"

# libraries the bundle expects from the host (the X11/Wayland client libraries of a desktop); a name
# here that is not a desktop library means a spec drop went too far
internal="$work/dist/apdesk/_internal"
host_libs="$(find "$internal" -name '*.so*' -type f -print0 \
    | LD_LIBRARY_PATH="$internal:$internal/PySide6/Qt/lib" xargs -0 -n 50 ldd 2>/dev/null \
    | awk '/not found/ {print $1}' | sort -u | tr '\n' ' ')"
echo "== not in the bundle, not on this machine (must come from the user's desktop): ${host_libs:-none}"

if [ "$run_test" = 1 ]; then
    export QT_QPA_PLATFORM="${QT_QPA_PLATFORM:-offscreen}"
    # run from a neutral folder, with no APDESK_RESOURCES, so only the bundle can supply the demo
    (
        cd "$work"
        unset APDESK_RESOURCES
        "$app" --version
        "$app" --demo --screenshot "$work/frozen_demo.png"
        test -s "$work/frozen_demo.png"
        "$app" solve "$work/dist/apdesk/_internal/resources/demo.apdesk.json" --json > "$work/frozen_solve.json"
        "$venv/bin/python" - "$work/frozen_solve.json" <<'EOF'
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc["ok"] is True, doc.get("error") or doc
assert doc["points_used"] >= 8 and 0 <= doc["rms_epipolar_px"] < 5, doc
print(f"== frozen solve OK: {doc['points_used']} points, rms {doc['rms_epipolar_px']:.3f} px")
EOF
    )
    echo "== smoke test passed (screenshot: $work/frozen_demo.png)"
fi
