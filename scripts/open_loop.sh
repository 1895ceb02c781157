#!/usr/bin/env bash
# Open-loop identification run (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() {
    cat >&2 <<'EOF'
Open-loop identification run: the winch driven through a pulse-rate profile (no controller),
recorded, then the gain and lag fitted from the recording.

  scripts/open_loop.sh [--profile "RATE_HZ:SECONDS ..."] [--params P.yaml]...
                       [--set NODE.PARAM=VALUE]... [--namespace NS] [--out DIR]

Output in DIR (default out/open_loop/<time>): bag/, identified.yaml (model_gain, model_lag,
noise_std for dmc_controller), logs/. Ctrl-C stops the motor first. Exit status 1 when a
node exits during the run (named on the last line) or the fit fails.
EOF
    exit 2
}

profile=()
while [ $# -gt 0 ]; do
    stack_common_option "$@"
    if [ "$STACK_SHIFT" -gt 0 ]; then shift "$STACK_SHIFT"; continue; fi
    case "$1" in
        --profile) profile=(--profile "${2:?--profile needs steps}"); shift 2 ;;
        -h|--help) usage ;;
        *) echo "open_loop.sh: unknown argument $1" >&2; usage ;;
    esac
done
stack_out_folder "$TETHER_ROOT/out/open_loop/$(date +%Y%m%d-%H%M%S)"

stack_prepare || exit $?
# Open loop: no controller and no planner; the profile alone drives the winch.
nodes=()
for name in "${STACK_NODES[@]}"; do
    case "$name" in dmc_controller|trajectory_publisher) ;; *) nodes+=("$name") ;; esac
done
STACK_NODES=("${nodes[@]}")
stack_trap_interrupt
stack_start_nodes
status=0 failure=""
# Wait for the stepper and the recorder to listen before the motor moves.
stack_start open_loop "${profile[@]}" --params "$STACK_OUT/params.yaml" --wait-for 2 \
    "${STACK_ROS_ARGS[@]}"
if stack_watch open_loop; then
    status="$STACK_STATUS"
    [ "$status" = 0 ] || failure="open_loop $(stack_exit_text "$status")"
    sleep 0.5   # the last readings reach the recorder
else
    status=1 failure="$STACK_DEAD $STACK_DEATH during the run"
fi
stack_stop_all || { status=1; failure="${failure:-some nodes did not stop}"; }
if [ "$status" != 0 ]; then
    echo "open_loop: FAILED: $failure (logs in $STACK_OUT/logs)" >&2
    exit "$status"
fi
"$TETHER_PY" -m tether_mpc.tools.identify "$STACK_OUT/bag" --out "$STACK_OUT/identified.yaml"
