#!/usr/bin/env bash
# Build the sdist and wheel from a clean checkout, check what the sdist holds, install the
# wheel into a fresh venv and run the demo and a headless solve from the installed copy.
#
#   packaging/check_dist.sh [--ref REF] [--work DIR] [--tests]
#
#   --ref REF   commit to build (default HEAD); cloned into WORK/src (uncommitted work is not built)
#   --work DIR  scratch folder (default /tmp/apdesk-dist): WORK/dist holds the artefacts
#   --tests     also run the test suite of the unpacked sdist against the installed wheel
#
# `build` goes into its own venv under WORK, never into the project's environment.  If the
# checkout has no top-level MANIFEST.in, packaging/MANIFEST.in.proposed is used (and said so).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
ref=HEAD
work=/tmp/apdesk-dist
run_tests=0
python="${PYTHON:-python3.11}"
while [ $# -gt 0 ]; do
    case "$1" in
        --ref) ref="$2"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        --tests) run_tests=1; shift ;;
        -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
        *) echo "check_dist.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
mkdir -p "$work"
work="$(cd "$work" && pwd)"
case "$work" in "$repo"|"$repo"/*) echo "check_dist.sh: --work must be outside $repo" >&2; exit 2 ;; esac

src="$work/src"
rm -rf "$src" "$work/dist" "$work/venv" "$work/unpacked"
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

"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet "$wheel"
share="$("$work/venv/bin/python" -c 'import sys; print(sys.prefix)')/share/apdesk/resources"
test -f "$share/demo.apdesk.json"

export QT_QPA_PLATFORM="${QT_QPA_PLATFORM:-offscreen}"
(
    cd "$work"   # not the checkout: the installed copy must find its own demo data
    unset APDESK_RESOURCES
    "$work/venv/bin/apdesk" --version
    "$work/venv/bin/python" -c 'from apdesk.demo.resources import resources_dir; print("== resources:", resources_dir())'
    "$work/venv/bin/apdesk" --demo --screenshot "$work/wheel_demo.png"
    test -s "$work/wheel_demo.png"
    "$work/venv/bin/apdesk" solve "$share/demo.apdesk.json" --json > "$work/wheel_solve.json"
    "$work/venv/bin/python" - "$work/wheel_solve.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc["ok"] is True, doc.get("error") or doc
assert doc["points_used"] >= 8 and 0 <= doc["rms_epipolar_px"] < 5, doc
print(f"== installed solve OK: {doc['points_used']} points, rms {doc['rms_epipolar_px']:.3f} px")
PY
)

if [ "$run_tests" = 1 ]; then
    mkdir -p "$work/unpacked"
    tar xzf "$sdist" -C "$work/unpacked"
    "$work/venv/bin/python" -m pip install --quiet "$wheel[test]"
    # run from the unpacked sdist with its apdesk/ hidden, so the tests exercise the installed wheel
    tree="$(ls -d "$work"/unpacked/apdesk-*)"
    mv "$tree/apdesk" "$tree/apdesk.src"
    (cd "$tree" && "$work/venv/bin/python" -m pytest -q -p no:cacheprovider -x tests) | tail -5
fi
echo "== check_dist passed (screenshot: $work/wheel_demo.png)"
