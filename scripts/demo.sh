#!/usr/bin/env bash
# The demo: the paper's deep cast on the running ROS 2 stack (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF'
The demo: the paper's deep cast (10 m, Figures 12-13) on the running ROS 2 stack (five node
processes, simulated plant), recorded, scored from what the nodes published, and reported.

  scripts/demo.sh [OUT_DIR]

Creates .venv on first use. Output in OUT_DIR (default out/demo/): bag/ (rosbag2, MCAP),
summary.json, samples.csv, report.png (from the bag: depth, error, pulse rate), run.png (the
run with the offline simulation of the same cast overlaid), params.yaml, cast.yaml, logs/.
EOF
    exit "$1"
}

case "${1:-}" in
    -h|--help) usage 0 ;;
    -*) echo "demo.sh: unknown argument $1" >&2; usage 2 ;;
esac
out="${1:-$TETHER_ROOT/out/demo}"
"$(dirname "$0")/run_cast.sh" --cast "$TETHER_ROOT/config/casts/deep.yaml" \
    --params "$TETHER_ROOT/config/bench.yaml" --out "$out"
tether_select_executables
"$TETHER_PY" -m tether_mpc.tools.report "$out" --out "$out" \
    --title "Deep cast (paper Figs. 12-13) on the ROS 2 stack, from its bag"
"$TETHER_PY" -m tether_mpc.tools.run_figure "$out" --offline --out "$out/run.png" \
    --title "Deep cast (paper Figs. 12-13): dmc on the ROS 2 stack and offline"
