#!/usr/bin/env bash
# Start one buoy's stack (simulated plant) for manual use, until Ctrl-C.
#
#   scripts/start_buoy.sh [--namespace NS] [--params P.yaml]... [--set NODE.PARAM=VALUE]...
#                         [--out DIR] [--emulate]
#
# Then, from another shell: scripts/send.sh [--namespace NS] --depth 2.0 (or --cast FILE).
# Logs go to DIR/logs (default out/buoys/<namespace>), the recording to DIR/bag-<time>.
# Ctrl-C stops the motor first.
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() { sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }

while [ $# -gt 0 ]; do
    stack_common_option "$@"
    if [ "$STACK_SHIFT" -gt 0 ]; then shift "$STACK_SHIFT"; continue; fi
    case "$1" in
        --emulate) STACK_EMULATE=1; shift ;;
        -h|--help) usage ;;
        *) echo "start_buoy.sh: unknown argument $1" >&2; usage ;;
    esac
done
stack_out_folder "$TETHER_ROOT/out/buoys/${STACK_NAMESPACE:-default}"

STACK_BAG="$STACK_OUT/bag-$(date +%Y%m%d-%H%M%S)"   # every session recorded
stack_prepare
stack_trap_interrupt
stack_start_nodes
ns_flag=""
[ -n "$STACK_NAMESPACE" ] && ns_flag=" --namespace $STACK_NAMESPACE"
echo "start_buoy: running. In another shell (same ROS_DOMAIN_ID=$ROS_DOMAIN_ID):"
echo "  scripts/send.sh$ns_flag --depth 2.0        # move to 2 m and hold"
echo "  scripts/send.sh$ns_flag --cast config/casts/shallow.yaml --wait"
echo "Ctrl-C here stops the motor, then every node."
while stack_running; do sleep 0.5; done
echo "start_buoy: $STACK_DEAD exited: stopping the rest" >&2
stack_stop_all
stack_report_failures || true
exit 1
