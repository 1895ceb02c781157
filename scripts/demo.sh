#!/usr/bin/env bash
# The demo: the paper's deep cast (10 m, Figures 12-13) with both controllers, offline, and a
# plot comparing them. Creates .venv on first use. Output goes to out/demo/ (or $1).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
ensure_venv runtime.txt
out="${1:-$TETHER_ROOT/out/demo}"
mkdir -p "$out"
cd "$TETHER_ROOT"
exec "$TETHER_VENV/bin/python" -m tether_mpc.compare --cast config/casts/deep.yaml \
    --params config/bench.yaml --plot "$out/deep_cast.png" --json-out "$out/summary.json"
