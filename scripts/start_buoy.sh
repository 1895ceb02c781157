#!/usr/bin/env bash
# Start one buoy's stack for manual use, until Ctrl-C (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() {
    cat >&2 <<'EOF'
Start one buoy's stack (simulated plant, or the emulated boards) for manual use, until Ctrl-C.

  scripts/start_buoy.sh [--namespace NS] [--params P.yaml]... [--set NODE.PARAM=VALUE]...
                        [--out DIR] [--emulate] [--one-process]

Then, from another shell: scripts/send.sh [--namespace NS] --depth 2.0 (or --cast FILE).
Logs go to DIR/logs (default out/buoys/<namespace>), the recording to DIR/bag-<time>.
--one-process: the five nodes in one process (the buoy executable, for small computers).
Ctrl-C stops the motor first. If a node exits, the rest are stopped (motor first) and the
script exits 1 naming it; if only the recorder exits, the winch goes on without a recording
(recorder.on_failure says whether the recorder stops the winch first).
EOF
    exit 2
}

while [ $# -gt 0 ]; do
    stack_common_option "$@"
    if [ "$STACK_SHIFT" -gt 0 ]; then shift "$STACK_SHIFT"; continue; fi
    case "$1" in
        --emulate) STACK_EMULATE=1; shift ;;
        --one-process) STACK_ONE_PROCESS=1; shift ;;
        -h|--help) usage ;;
        *) echo "start_buoy.sh: unknown argument $1" >&2; usage ;;
    esac
done
stack_out_folder "$TETHER_ROOT/out/buoys/${STACK_NAMESPACE:-default}"

STACK_BAG="$STACK_OUT/bag-$(date +%Y%m%d-%H%M%S)"   # every session recorded
stack_prepare || exit $?
stack_trap_interrupt
stack_start_nodes
ns_flag=""
[ -n "$STACK_NAMESPACE" ] && ns_flag=" --namespace $STACK_NAMESPACE"
echo "start_buoy: running. In another shell (same ROS_DOMAIN_ID=$ROS_DOMAIN_ID):"
echo "  scripts/send.sh$ns_flag --depth 2.0        # move to 2 m and hold"
echo "  scripts/send.sh$ns_flag --cast config/casts/shallow.yaml --wait"
echo "Ctrl-C here stops the motor, then every node."
while true; do
    while stack_running; do sleep 0.5; done
    if [ "$STACK_DEAD" = recorder ]; then
        echo "start_buoy: recorder $STACK_DEATH: the winch goes on WITHOUT a recording (see" \
            "$STACK_OUT/logs/recorder.log)" >&2
        continue
    fi
    break
done
echo "start_buoy: $STACK_DEAD $STACK_DEATH: stopping the rest (motor first)" >&2
stack_stop_all
stack_report_failures || true
exit 1
