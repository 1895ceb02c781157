#!/usr/bin/env bash
# Open-loop identification run: the winch driven through a pulse-rate profile (no controller),
# recorded, then the gain and lag fitted from the recording.
#
#   scripts/open_loop.sh [--profile "RATE_HZ:SECONDS ..."] [--params P.yaml]...
#                        [--set NODE.PARAM=VALUE]... [--namespace NS] [--out DIR]
#
# Output in DIR (default out/open_loop/<time>): bag/, identified.yaml (model_gain, model_lag,
# noise_std for dmc_controller), logs/. Ctrl-C stops the motor first.
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }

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

stack_prepare
STACK_NODES=(sim_plant stepper_pfm depth_sensor)   # no controller: open loop
stack_trap_interrupt
stack_start_nodes
tether_argv open_loop
status=0
# Wait for the stepper and the recorder to listen before the motor moves.
"${TETHER_ARGV[@]}" "${profile[@]}" --params "$STACK_OUT/params.yaml" --wait-for 2 \
    "${STACK_ROS_ARGS[@]}" || status=$?
sleep 0.5   # the last readings reach the recorder
stack_stop_all
[ "$status" = 0 ] || exit "$status"
"$TETHER_PY" -m tether_mpc.identify "$STACK_OUT/bag" --out "$STACK_OUT/identified.yaml"
