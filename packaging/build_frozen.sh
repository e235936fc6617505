#!/usr/bin/env bash
# Build the frozen (PyInstaller, onedir) apdesk from a clean checkout, then smoke-test it.
#
#   packaging/build_frozen.sh [--ref REF] [--src DIR] [--wheel WHL [--find-links DIR]] [--work DIR] [--no-test]
#
#   --ref REF         commit to build (default HEAD of the repository this script lives in); it is
#                     cloned into WORK/src, so uncommitted changes are NOT in the build
#   --src DIR         build this tree instead of a fresh clone (it gets build/ and *.egg-info from pip)
#   --wheel WHL       freeze this apdesk wheel (check_dist.sh's) instead of installing the source tree;
#                     --find-links DIR takes its dependencies from a wheelhouse (offline, same versions)
#   --work DIR        scratch folder (default /tmp/apdesk-frozen); holds the build venv, PyInstaller's
#                     work files and the result WORK/dist/apdesk/apdesk
#   --no-test         skip the smoke test
#
# PyInstaller is installed into a venv under WORK, never into the project's environment. The bundle is
# made from the installed package (its data as the wheel holds it: apdesk/resources, apdesk/qt/icons).
# Needs: python3.11 (or $PYTHON), git, network access to PyPI (or a filled pip cache).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
ref=HEAD
src=""
wheel=""
find_links=""
work=/tmp/apdesk-frozen
run_test=1
python="${PYTHON:-python3.11}"

while [ $# -gt 0 ]; do
    case "$1" in
        --ref) ref="$2"; shift 2 ;;
        --src) src="$(cd "$2" && pwd)"; shift 2 ;;
        --wheel) wheel="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"; shift 2 ;;
        --find-links) find_links="$(cd "$2" && pwd)"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --no-test) run_test=0; shift ;;
        -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
        *) echo "build_frozen.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

mkdir -p "$work"
work="$(cd "$work" && pwd)"
case "$work" in "$repo"|"$repo"/*)
    echo "build_frozen.sh: --work must be outside the repository ($repo)" >&2; exit 2 ;;
esac

if [ -z "$src" ] && [ -n "$wheel" ]; then
    src="$repo"   # only the spec is read from the tree; the code and data come from the wheel
elif [ -z "$src" ]; then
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
if [ -n "$wheel" ]; then
    offline=()
    if [ -n "$find_links" ]; then offline=(--no-index --find-links "$find_links"); fi
    "$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$wheel"
    "$venv/bin/python" -m pip install --quiet "${offline[@]}" "$wheel"
else
    "$venv/bin/python" -m pip install --quiet --force-reinstall --no-deps "$src"
    "$venv/bin/python" -m pip install --quiet "$src"
fi

rm -rf "$work/dist" "$work/build"
# from the work folder: a checkout in the current folder would shadow the installed package in the analysis
(cd "$work" && "$venv/bin/pyinstaller" --noconfirm --log-level WARN \
    --distpath "$work/dist" --workpath "$work/build" \
    "$src/packaging/pyinstaller/apdesk.spec")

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
        # --debug logs where the demo data was found: it must be the bundle's own package data
        APDESK_LOG_DIR="$work/logs" "$app" --debug --demo --screenshot "$work/frozen_demo.png" 2> "$work/frozen_demo.log"
        test -s "$work/frozen_demo.png"
        grep -q "demo data in $work/dist/apdesk/_internal/apdesk/resources\$" "$work/frozen_demo.log" \
            || { echo "== the frozen app did not take its bundled demo data:"; grep "demo data" "$work/frozen_demo.log"; exit 1; }
        "$app" solve "$work/dist/apdesk/_internal/apdesk/resources/demo.apdesk.json" --json > "$work/frozen_solve.json"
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
