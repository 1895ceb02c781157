#!/usr/bin/env bash
# Start one buoy's stack for manual use or as a service, until Ctrl-C (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
source "$(dirname "$0")/lib/stack.sh"

usage() {
    cat >&2 <<'EOF_USAGE'
Start one buoy's stack (simulated plant, the emulated boards, or the boards), until Ctrl-C.

  scripts/start_buoy.sh [--namespace NS] [--params P.yaml]... [--set NODE.PARAM=VALUE]...
                        [--out DIR] [--emulate | --firmware | --no-sim-plant] [--one-process]
                        [--mission FILE] [--state-dir DIR] [--data-dir DIR]
                        [--no-recorder] [--no-mission] [--log-stdout]
                        [--log-max-mb MB] [--log-keep N] [--recorder-retry S]

Then, from another shell: scripts/send.sh [--namespace NS] --depth 2.0 (or --cast FILE).
Logs go to DIR/logs (default DIR: out/buoys/<namespace>; a previous run's, if any, are moved to
DIR/logs-<UTC yyyymmdd-HHMMSS> first, the newest 10 kept); one bag per cast to
DIR/bags/<YYYY-MM-DD>/<HHMMSS>-plan<N>-n<SEQ> (the recorder's split cast;
recorder.max_total_size and recorder.min_free_space bound them). The state kept across
restarts goes to --state-dir (default DIR/state), the daily hold files to --data-dir (default
DIR/data).
--one-process: the five nodes in one process (the buoy executable, for small computers).
--emulate: the emulated boards (tools/emulator.py) instead of sim_plant; --firmware: the boards'
  real firmware under simavr instead (scripts/build_firmware.sh builds it).
--no-sim-plant: no simulated plant, the boards on the ports the parameters set (hardware).
--mission FILE: the mission node runs FILE from the start (checked first); without it the
  mission node waits for a mission on its topic (scripts/send.sh --mission FILE).
--no-recorder, --no-mission: leave that process out (a service unit runs it on its own).
--log-stdout: every process's output to this script's output (the journal, under systemd).
--log-max-mb MB, --log-keep N: each log in DIR/logs is rotated once it passes MB (default 10),
  to NAME.log.1 .. NAME.log.N (default 4), checked every 30 s: at most (N + 1) x MB per log.
Ctrl-C (or SIGTERM) stops the motor first. If a node exits, the rest are stopped (motor first)
and the script exits 1 naming it; if only the recorder or the mission node exits, the winch
goes on without it (recorder.on_failure says whether the recorder stops the winch first). A
recorder that exits 3 (a bag it could not write: a full disk) is started again S s later
(--recorder-retry S, default 30; then 2 S, 4 S, ... at most 10 min apart while it keeps
failing); it records again once the free space is above recorder.min_free_space plus
free_space_margin.
EOF_USAGE
    exit 2
}

STACK_MISSION=1 STACK_MISSION_FILE="" STACK_STATE_DIR="" STACK_DATA_DIR="" no_sim_plant=0
log_max_mb=10 log_keep=4 recorder_retry=30
while [ $# -gt 0 ]; do
    stack_common_option "$@"
    if [ "$STACK_SHIFT" -gt 0 ]; then shift "$STACK_SHIFT"; continue; fi
    case "$1" in
        --emulate) STACK_EMULATE=1; shift ;;
        --firmware) STACK_FIRMWARE=1; shift ;;
        --one-process) STACK_ONE_PROCESS=1; shift ;;
        --no-sim-plant) no_sim_plant=1; shift ;;
        --mission) STACK_MISSION_FILE="${2:?--mission needs a file}"; shift 2 ;;
        --state-dir) STACK_STATE_DIR="${2:?--state-dir needs a folder}"; shift 2 ;;
        --data-dir) STACK_DATA_DIR="${2:?--data-dir needs a folder}"; shift 2 ;;
        --no-recorder) STACK_RECORD=0; shift ;;
        --no-mission) STACK_MISSION=0; shift ;;
        --log-stdout) STACK_LOG_STDOUT=1; shift ;;
        --log-max-mb) log_max_mb="${2:?--log-max-mb needs a size in MB}"; shift 2 ;;
        --log-keep) log_keep="${2:?--log-keep needs a count}"; shift 2 ;;
        --recorder-retry) recorder_retry="${2:?--recorder-retry needs seconds}"; shift 2 ;;
        -h|--help) usage ;;
        *) echo "start_buoy.sh: unknown argument $1" >&2; usage ;;
    esac
done
if ! [[ "$log_max_mb" =~ ^[0-9]+(\.[0-9]+)?$ ]] || ! [[ "$log_keep" =~ ^[1-9][0-9]?$ ]]; then
    echo "start_buoy.sh: --log-max-mb needs a size in MB, --log-keep a count 1 .. 99" >&2; exit 2
fi
if ! [[ "$recorder_retry" =~ ^[1-9][0-9]{0,2}$ ]] || [ "$recorder_retry" -gt 600 ]; then
    echo "start_buoy.sh: --recorder-retry needs whole seconds 1 .. 600" >&2; exit 2
fi
log_max_bytes="$(awk -v mb="$log_max_mb" 'BEGIN { printf "%d", mb * 1048576 }')"
if [ "$STACK_MISSION" = 0 ] && [ -n "$STACK_MISSION_FILE" ]; then
    echo "start_buoy.sh: --mission and --no-mission together" >&2; exit 2
fi
if [ -n "$STACK_MISSION_FILE" ]; then
    if [ ! -f "$STACK_MISSION_FILE" ]; then
        echo "start_buoy.sh: no mission file $STACK_MISSION_FILE" >&2; exit 2
    fi
    STACK_MISSION_FILE="$(cd "$(dirname "$STACK_MISSION_FILE")" && pwd)/$(basename "$STACK_MISSION_FILE")"
fi
stack_out_folder "$TETHER_ROOT/out/buoys/${STACK_NAMESPACE:-default}"
absolute() { mkdir -p "$1" && (cd "$1" && pwd); }
STACK_STATE_DIR="$(absolute "${STACK_STATE_DIR:-$STACK_OUT/state}")"
STACK_DATA_DIR="$(absolute "${STACK_DATA_DIR:-$STACK_OUT/data}")"
STACK_BAG="$STACK_OUT/bags" STACK_SPLIT=cast   # every session recorded, one bag per cast

tether_select_executables || exit 1
if [ "$STACK_MISSION" = 1 ] && [ ! -x "$TETHER_LIB/mission" ]; then
    if [ -n "$STACK_MISSION_FILE" ]; then
        echo "start_buoy.sh: --mission: no mission executable in $TETHER_LIB" >&2; exit 1
    fi
    echo "start_buoy: no mission executable in $TETHER_LIB: running without the mission node" >&2
    STACK_MISSION=0
fi
stack_prepare || exit $?
if [ "$no_sim_plant" = 1 ]; then
    STACK_NODES=("${STACK_NODES[@]/sim_plant/}")
    if [ "${STACK_EMULATE:-0}" != 1 ]; then
        # Without a plant the nodes need their boards: refuse a run with nothing to drive.
        "$TETHER_PY" - "$STACK_OUT/params.yaml" <<'PY' || exit 2
import sys
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import node_parameters
merged = collect_parameters([sys.argv[1]])
missing = [f'{node}.port' for node in ('stepper_pfm', 'depth_sensor')
           if not node_parameters(merged, node).get('port')]
if missing:
    sys.exit(f'error: --no-sim-plant needs the boards\' ports: set {" and ".join(missing)}')
PY
    fi
fi
# A restart by hand into the same folder keeps what the last run logged (a crash's story).
stack_keep_logs 10 || exit 1
stack_trap_interrupt
stack_start_nodes
ns_flag=""
[ -n "$STACK_NAMESPACE" ] && ns_flag=" --namespace $STACK_NAMESPACE"
echo "start_buoy: running. In another shell (same ROS_DOMAIN_ID=$ROS_DOMAIN_ID):"
echo "  scripts/send.sh$ns_flag --depth 2.0        # move to 2 m and hold"
echo "  scripts/send.sh$ns_flag --cast config/casts/shallow.yaml --wait"
echo "State kept in $STACK_STATE_DIR; bags in $STACK_BAG; hold files in $STACK_DATA_DIR."
echo "Ctrl-C here stops the motor, then every node."
where() { [ "${STACK_LOG_STDOUT:-0}" = 1 ] && echo "above" || echo "$STACK_OUT/logs/$1.log"; }
checks=0 recorder_due="" recorder_wait="$recorder_retry"
while true; do
    while stack_running; do
        sleep 0.5
        checks=$(( checks + 1 ))
        if [ $(( checks % 60 )) = 0 ] && [ "${STACK_LOG_STDOUT:-0}" != 1 ]; then
            stack_rotate_logs "$log_max_bytes" "$log_keep"
        fi
        if [ -n "$recorder_due" ] && [ "$SECONDS" -ge "$recorder_due" ]; then
            recorder_due=""
            STACK_APPEND_LOG=1 stack_start recorder "${STACK_ROS_ARGS[@]}"
            echo "start_buoy: recorder started again (it records once the free space is above" \
                "recorder.min_free_space plus free_space_margin, and says so)" >&2
        fi
    done
    case "$STACK_DEAD" in
        recorder)
            if [ "$STACK_DEATH" = "exited with status 3" ]; then
                echo "start_buoy: recorder $STACK_DEATH: a bag could not be written (a full" \
                    "disk?); the winch goes on unrecorded; the recorder starts again in" \
                    "$recorder_wait s (see $(where recorder))" >&2
                recorder_due=$(( SECONDS + recorder_wait ))
                recorder_wait=$(( recorder_wait * 2 > 600 ? 600 : recorder_wait * 2 ))
            else
                echo "start_buoy: recorder $STACK_DEATH: the winch goes on WITHOUT a recording" \
                    "(see $(where recorder))" >&2
            fi
            continue ;;
        mission)
            echo "start_buoy: mission $STACK_DEATH: the winch goes on, no further casts are" \
                "started (see $(where mission))" >&2
            continue ;;
    esac
    break
done
echo "start_buoy: $STACK_DEAD $STACK_DEATH: stopping the rest (motor first)" >&2
stack_stop_all
stack_report_failures || true
exit 1
