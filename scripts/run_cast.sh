#!/usr/bin/env bash
# Run one cast on the running ROS 2 stack (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() {
    cat >&2 <<'EOF'
Run one cast on the running ROS 2 stack: the five nodes as separate processes (simulated
plant), a monitor that scores the cast from what the nodes publish, then a clean stop.

  scripts/run_cast.sh --cast CAST.yaml [--params P.yaml]... [--set NODE.PARAM=VALUE]...
                      [--namespace NS] [--out DIR] [--start-delay S] [--quiet]
                      [--emulate | --firmware] [--one-process]

--one-process: the five nodes in one process (the buoy executable, for small computers),
logging to DIR/logs/buoy.log.
--emulate: the firmware emulator's stepper and sensor boards on pseudo-terminals instead of
sim_plant, so stepper_pfm and depth_sensor run through their serial code.
--firmware: the same through the boards' real firmware (firmware/tether_board, built for the
Mega 2560 by scripts/build_firmware.sh, both roles) run by simavr, the plant behind its pins.
Output in DIR (default out/runs/<time>): params.yaml and cast.yaml (exactly what ran),
bag/ (every topic, rosbag2 MCAP), logs/<node>.log, samples.csv and summary.json.
Ctrl-C stops the motor first, then the rest. Exit status: 0 when the cast was done and
scored; 1 when it was not (a node exited, the monitor timed out, a node would not stop: the
last line says which); 2 for bad arguments, parameters or cast plan.
EOF
    exit 2
}

cast="" start_delay="2.0" quiet=()
while [ $# -gt 0 ]; do
    stack_common_option "$@"
    if [ "$STACK_SHIFT" -gt 0 ]; then shift "$STACK_SHIFT"; continue; fi
    case "$1" in
        --cast) cast="${2:?--cast needs a file}"; shift 2 ;;
        --start-delay) start_delay="${2:?--start-delay needs seconds}"; shift 2 ;;
        --quiet) quiet=(--quiet); shift ;;
        --emulate) STACK_EMULATE=1; shift ;;
        --firmware) STACK_FIRMWARE=1; shift ;;
        --one-process) STACK_ONE_PROCESS=1; shift ;;
        -h|--help) usage ;;
        *) echo "run_cast.sh: unknown argument $1" >&2; usage ;;
    esac
done
[ -n "$cast" ] || { echo "run_cast.sh: --cast is required" >&2; usage; }
stack_out_folder "$TETHER_ROOT/out/runs/$(date +%Y%m%d-%H%M%S)"

STACK_MONITOR=1
stack_prepare --cast "$cast" --start-delay "$start_delay" || exit $?
echo "run_cast: cast $cast (${STACK_DURATION} s) starts in ${start_delay} s; output in $STACK_OUT"
stack_trap_interrupt
stack_start_nodes
timeout="$(awk -v d="$STACK_DURATION" -v s="$start_delay" 'BEGIN { print d + s + 30 }')"
stack_start cast_monitor --out "$STACK_OUT" --params "$STACK_OUT/params.yaml" \
    --timeout "$timeout" "${quiet[@]}" "${STACK_ROS_ARGS[@]}"
# The monitor's progress and summary go to the terminal as well as to its log.
tail -n +1 -f "$STACK_OUT/logs/cast_monitor.log" --pid "${STACK_PIDS[cast_monitor]}" &
follower=$!

status=0 failure=""
if stack_watch cast_monitor; then
    status="$STACK_STATUS"
    [ "$status" = 0 ] || failure="cast_monitor $(stack_exit_text "$status")"
else
    status=1 failure="$STACK_DEAD $STACK_DEATH during the cast"
fi
stack_stop_all || { status=1; failure="${failure:-some nodes did not stop}"; }
wait "$follower" 2>/dev/null || true
stack_report_failures || { status=1; failure="${failure:-a node logged a failure}"; }
if [ "$status" = 0 ]; then
    echo "run_cast: summary in $STACK_OUT/summary.json"
else
    echo "run_cast: FAILED: $failure (logs in $STACK_OUT/logs)" >&2
fi
exit "$status"
