#!/usr/bin/env bash
# Makes the virtual environment the peer benchmark and accuracy scripts run in:
# pymeshlab (MeshLab's filters) and libigl (igl.principal_curvature), both from PyPI.
# A developer tool: .ci/run does not use it.
#
#   tools/peers/setup.sh [VENV]        (default: $HOME/.cache/xtoon-peers-venv)
set -euo pipefail
venv="${1:-${XTOON_PEERS_VENV:-$HOME/.cache/xtoon-peers-venv}}"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet numpy pymeshlab libigl
"$venv/bin/python" - <<'PY'
import igl, numpy, pymeshlab
print("numpy", numpy.__version__, "pymeshlab", pymeshlab.__version__ if hasattr(pymeshlab, "__version__") else "?", "libigl", getattr(igl, "__version__", "?"))
PY
echo "$venv"
