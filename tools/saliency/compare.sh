#!/usr/bin/env bash
# Cold `xtoon analyze` exact saliency against a vectorised numpy/scipy implementation of the
# same definition (saliency_reference.py), interleaved in one run, medians of ROUNDS rounds.
# A dev tool: not run by .ci/run. Needs PyPI for the venv (numpy, scipy).
#
#   tools/saliency/compare.sh [MESH.obj] [ROUNDS]
#
# Default mesh: $XTOON_MESHES/nefertiti_lowres.obj (or ../shared/meshes), 5 rounds. Builds
# the release `xtoon` into $CARGO_TARGET_DIR (default ~/.cache/bevy_xtoon-target).
set -euo pipefail
cd "$(dirname "$0")/../.."
meshes="${XTOON_MESHES:-../shared/meshes}"
mesh="${1:-$meshes/nefertiti_lowres.obj}"
rounds="${2:-5}"
venv="${XTOON_SALIENCY_VENV:-$HOME/.cache/xtoon-saliency-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q numpy scipy
fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bevy_xtoon-target}"
cargo build -q --release -p xtoon_cli
xtoon="$CARGO_TARGET_DIR/release/xtoon"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

xtoon_s=(); numpy_s=()
for round in $(seq "$rounds"); do
    line="$("$xtoon" analyze "$mesh" --out "$work/x.csv" --attributes curvature,saliency \
        --saliency-mode exact --timings 2>/dev/null)"
    xtoon_s+=("$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["seconds"]["saliency"])' "$line")")
    line="$("$venv/bin/python" tools/saliency/saliency_reference.py "$mesh" "$work/x.csv")"
    numpy_s+=("$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["seconds"])' "$line")")
    echo "round $round: xtoon ${xtoon_s[-1]} s, numpy ${numpy_s[-1]} s ($line)"
done
python3 - "${xtoon_s[*]}" "${numpy_s[*]}" <<'PY'
import statistics, sys
x = statistics.median(map(float, sys.argv[1].split()))
n = statistics.median(map(float, sys.argv[2].split()))
print(f"median: xtoon exact saliency {x:.4f} s, numpy/scipy {n:.3f} s, ratio {n / x:.1f}x")
PY
