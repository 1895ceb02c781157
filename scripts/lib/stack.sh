# Start and stop the nodes of one buoy's stack as separate processes; sourced by the scripts
# after env.sh. The caller sets STACK_OUT (run folder) and STACK_NAMESPACE (may be empty);
# optional inputs: STACK_RECORD (1: run the recorder, default), STACK_MONITOR (1: cast_monitor
# listens too), STACK_EMULATE (1: the firmware emulator's boards instead of sim_plant),
# STACK_FIRMWARE (1: the boards' real firmware under simavr instead, scripts/build_firmware.sh),
# STACK_ONE_PROCESS (1: the nodes in one `buoy` process, one executor, logs in logs/buoy.log),
# STACK_BAG (the recording's folder), STACK_SPLIT (cast: one bag per cast, STACK_BAG their root,
# kept from run to run), STACK_MISSION (1: the mission node too, its own process, with
# STACK_MISSION_FILE, may be empty, and STACK_DATA_DIR), STACK_STATE_DIR (the shared state_dir;
# empty: nothing kept), STACK_LOG_STDOUT (1: each process's output to this script's output, the
# journal under systemd, instead of STACK_OUT/logs). stack_prepare sets STACK_NODES (the nodes
# to start, from tether_mpc.stack.NODES: the one list, kept in Python); a caller may trim it
# after. Functions return non-zero on failure; none exits.
# shellcheck shell=bash

declare -A STACK_PIDS=()
STACK_ARGS=() STACK_NAMESPACE="" STACK_OUT="" STACK_NODES=()
# Every process this script starts exits (safely: the stepper stops its motor) when the script
# is gone, even after a kill -9 of the script: nothing runs a cast with nobody watching.
export TETHER_EXIT_WITH_PARENT=1

# stack_common_option ARGS...: take one of the options every stack script has (--params,
# --set, --namespace, --out) from the front of ARGS; sets STACK_SHIFT to the words it took
# (0 if the first is not one of them).
stack_common_option() {
    STACK_SHIFT=2
    case "$1" in
        --params) STACK_ARGS+=(--params "${2:?--params needs a file}") ;;
        --set) STACK_ARGS+=(--set "${2:?--set needs NODE.PARAM=VALUE}") ;;
        --namespace) STACK_NAMESPACE="${2:?--namespace needs a name}" ;;
        --out) STACK_OUT="${2:?--out needs a folder}" ;;
        *) STACK_SHIFT=0 ;;
    esac
}

# stack_out_folder DEFAULT: make STACK_OUT (DEFAULT if unset) and turn it into an absolute path.
stack_out_folder() {
    STACK_OUT="${STACK_OUT:-$1}"
    mkdir -p "$STACK_OUT" || return 1
    STACK_OUT="$(cd "$STACK_OUT" && pwd)"
}

# stack_yaml_text TEXT: TEXT as a YAML single-quoted string (a --set value that stays text).
stack_yaml_text() {
    local quote="'"
    echo "'${1//$quote/$quote$quote}'"
}

# stack_prepare ARGS...: check and write STACK_OUT/params.yaml (python -m tether_mpc.tools.prepare
# arguments, after STACK_ARGS); sets STACK_DURATION (the cast's length, s) and STACK_BAG (default
# STACK_OUT/bag). Returns 2 on bad input (1 when the executables cannot be had), before
# anything starts.
stack_prepare() {
    mkdir -p "$STACK_OUT/logs"
    tether_select_executables || return 1
    local nodes
    nodes="$("$TETHER_PY" -c 'from tether_mpc.stack import NODES; print(*NODES)')" || return 1
    read -ra STACK_NODES <<<"$nodes"
    # The cast starts once the controller, the recorder and the monitor listen (as many as run).
    local listeners=$(( 1 + ${STACK_RECORD:-1} + ${STACK_MONITOR:-0} ))
    STACK_BAG="${STACK_BAG:-$STACK_OUT/bag}"
    local kept=()
    if [ "${STACK_SPLIT:-none}" = cast ]; then
        kept+=(--set recorder.split=cast)
    fi
    if [ -n "${STACK_STATE_DIR:-}" ]; then
        mkdir -p "$STACK_STATE_DIR" || return 2
        kept+=(--set "/**.state_dir=$(stack_yaml_text "$STACK_STATE_DIR")")
    fi
    if [ "${STACK_MISSION:-0}" = 1 ]; then
        [ -z "${STACK_DATA_DIR:-}" ] || mkdir -p "$STACK_DATA_DIR" || return 2
        kept+=(--set "mission.mission_file=$(stack_yaml_text "${STACK_MISSION_FILE:-}")"
               --set "mission.data_dir=$(stack_yaml_text "${STACK_DATA_DIR:-}")")
    fi
    # Through the parameter file: a -p on the command line does not override a node's own
    # section of a --params-file.
    local boards=()
    if [ "${STACK_FIRMWARE:-0}" = 1 ]; then
        if [ "${STACK_EMULATE:-0}" = 1 ]; then
            echo "error: --emulate and --firmware together" >&2
            return 2
        fi
        "$TETHER_ROOT/scripts/build_firmware.sh" --quiet --role both || return 1
        STACK_EMULATE=1 STACK_BOARDS=firmware
    fi
    if [ "${STACK_EMULATE:-0}" = 1 ]; then
        # The firmware emulator's boards replace sim_plant; the nodes use the serial path.
        mkdir -p "$STACK_OUT/dev"
        boards=(--set "stepper_pfm.port=$STACK_OUT/dev/stepper"
                --set "depth_sensor.port=$STACK_OUT/dev/sensor")
        STACK_NODES=("${STACK_NODES[@]/sim_plant/}")
    fi
    STACK_DURATION="$("$TETHER_PY" -m tether_mpc.tools.prepare --out "$STACK_OUT" "${STACK_ARGS[@]}" "$@" \
        --set "trajectory_publisher.wait_for_subscribers=$listeners" \
        --set "recorder.output=$STACK_BAG" "${kept[@]}" "${boards[@]}")" || return 2
    if [ "${STACK_MISSION:-0}" = 1 ] && [ -n "${STACK_MISSION_FILE:-}" ]; then
        stack_check_mission "$STACK_MISSION_FILE" || return 2
    fi
    STACK_ROS_ARGS=(--ros-args --params-file "$STACK_OUT/params.yaml")
    if [ -n "${STACK_NAMESPACE:-}" ]; then
        STACK_ROS_ARGS+=(-r "__ns:=/${STACK_NAMESPACE#/}")
    fi
}

# stack_spawn NAME COMMAND...: start COMMAND in a session (and process group) of its own, its
# output in STACK_OUT/logs/NAME.log; a Ctrl-C at the terminal reaches only the script, which
# stops the nodes in a safe order. With STACK_APPEND_LOG=1 (a node started again) the log is
# added to, not emptied first.
stack_spawn() {
    local name="$1"; shift
    if [ "${STACK_LOG_STDOUT:-0}" = 1 ]; then
        setsid "$@" 2>&1 &
    else
        # There before anyone follows it; O_APPEND, so that stack_rotate_logs can empty it.
        [ "${STACK_APPEND_LOG:-0}" = 1 ] || : >"$STACK_OUT/logs/$name.log"
        setsid "$@" >>"$STACK_OUT/logs/$name.log" 2>&1 &
    fi
    STACK_PIDS[$name]=$!
}

# stack_rotate_logs MAX_BYTES KEEP: each STACK_OUT/logs/*.log larger than MAX_BYTES is copied to
# NAME.log.1 (older copies moved on to .2 .. .KEEP, the oldest dropped) and emptied in place:
# its process writes with O_APPEND, so it goes on at the start of the file. Each log then takes
# at most (KEEP + 1) x MAX_BYTES (plus what is written between two calls).
stack_rotate_logs() {
    local max="$1" keep="$2" log size k
    for log in "$STACK_OUT"/logs/*.log; do
        [ -f "$log" ] || continue
        size="$(stat -c %s "$log" 2>/dev/null)" || continue
        if [ "$size" -le "$max" ]; then
            continue
        fi
        for (( k = keep - 1; k >= 1; k-- )); do
            if [ -f "$log.$k" ]; then mv -f "$log.$k" "$log.$(( k + 1 ))"; fi
        done
        if cp -f "$log" "$log.1"; then : >"$log"; fi
    done
    return 0
}

# stack_keep_logs KEEP: if STACK_OUT/logs holds a non-empty log (a run before this one, maybe the
# crash to read: stack_spawn empties each log it starts), move that folder to
# STACK_OUT/logs-<UTC yyyymmdd-HHMMSS>, say so on stderr, and remove the oldest such folders
# beyond KEEP (saying so too). Leaves an empty STACK_OUT/logs.
stack_keep_logs() {
    local logs="$STACK_OUT/logs" me kept base n=1 folder old=()
    me="$(basename "$0" .sh)"
    if [ -n "$(find "$logs" -maxdepth 1 -type f -name '*.log' -size +0c -print -quit \
        2>/dev/null)" ]; then
        kept="$STACK_OUT/logs-$(date -u +%Y%m%d-%H%M%S)"
        # Two starts within a second: a suffix, which sorts after the first.
        base="$kept"
        while [ -e "$kept" ]; do n=$(( n + 1 )); kept="$base-$n"; done
        mv "$logs" "$kept" || return 1
        echo "$me: the previous run's logs are in $kept" >&2
    fi
    mkdir -p "$logs" || return 1
    # The names sort as the times they carry (UTC, fixed width), oldest first.
    mapfile -t old < <(find "$STACK_OUT" -mindepth 1 -maxdepth 1 -type d \
        -name 'logs-[0-9][0-9][0-9][0-9][0-9][0-9][0-9][0-9]-[0-9][0-9][0-9][0-9][0-9][0-9]*' |
        LC_ALL=C sort | head -n -"$1")
    for folder in "${old[@]}"; do
        rm -rf -- "$folder" || return 1
        echo "$me: removed $folder (only the newest $1 runs' logs are kept)" >&2
    done
}

# stack_check_mission FILE: check a mission file as the mission node will (with the run's
# parameters in STACK_OUT/params.yaml); say why and return 2 when it is refused.
stack_check_mission() {
    "$TETHER_PY" - "$1" "$STACK_OUT/params.yaml" <<'PY' || return 2
import sys
from tether_mpc.core.mission import MissionError
from tether_mpc.io.missions import load_mission
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import node_settings
try:
    load_mission(sys.argv[1], node_settings(collect_parameters([sys.argv[2]]), 'mission'))
except (MissionError, ValueError) as error:
    sys.exit(f'error: {error}')
PY
}

# stack_start NAME [ARGS...]: start this package's executable NAME.
stack_start() {
    local name="$1"; shift
    tether_argv "$name"
    stack_spawn "$name" "${TETHER_ARGV[@]}" "$@"
    echo "started $name (pid ${STACK_PIDS[$name]}): ${TETHER_ARGV[*]} $*"
}

# stack_start_nodes: the recorder first (into STACK_BAG, replaced; none if STACK_RECORD=0), so
# that it hears everything, then the nodes.
stack_start_nodes() {
    local name
    echo "ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" \
        "namespace=/${STACK_NAMESPACE#/} logs in $STACK_OUT/logs"
    if [ "${STACK_RECORD:-1}" = 1 ]; then
        # One bag per cast: the root keeps the bags of earlier runs (the size bound prunes it).
        [ "${STACK_SPLIT:-none}" = cast ] || rm -rf "$STACK_BAG"
        stack_start recorder "${STACK_ROS_ARGS[@]}"
        sleep 0.5  # the recorder's subscriptions exist before the first message is sent
    fi
    if [ "${STACK_BOARDS:-}" = firmware ]; then
        stack_spawn firmware "$TETHER_PY" -m tether_mpc.tools.firmware \
            --params "$STACK_OUT/params.yaml" \
            --stepper "$STACK_OUT/dev/stepper" --sensor "$STACK_OUT/dev/sensor"
        echo "started the boards' firmware under simavr (pid ${STACK_PIDS[firmware]}):" \
            "$STACK_OUT/dev/stepper, $STACK_OUT/dev/sensor"
    elif [ "${STACK_EMULATE:-0}" = 1 ]; then
        stack_spawn emulator "$TETHER_PY" -m tether_mpc.tools.emulator \
            --params "$STACK_OUT/params.yaml" \
            --stepper "$STACK_OUT/dev/stepper" --sensor "$STACK_OUT/dev/sensor"
        echo "started the board emulator (pid ${STACK_PIDS[emulator]}): $STACK_OUT/dev/stepper," \
            "$STACK_OUT/dev/sensor"
    fi
    if [ "${STACK_ONE_PROCESS:-0}" = 1 ]; then
        local options=()
        [[ " ${STACK_NODES[*]} " == *" sim_plant "* ]] || options=(--no-sim-plant)
        stack_start buoy "${options[@]}" "${STACK_ROS_ARGS[@]}"
        stack_start_mission
        return
    fi
    for name in "${STACK_NODES[@]}"; do
        [ -n "$name" ] && stack_start "$name" "${STACK_ROS_ARGS[@]}"
    done
    stack_start_mission
}

# stack_start_mission: the mission node, after the nodes it commands (if STACK_MISSION=1).
stack_start_mission() {
    [ "${STACK_MISSION:-0}" = 1 ] || return 0
    stack_start mission "${STACK_ROS_ARGS[@]}"
}

# stack_alive NAME: true while any process of NAME's process group runs (a launcher's child
# counts, even when the launcher is gone).
stack_alive() {
    local pid="${STACK_PIDS[$1]:-}"
    [ -n "$pid" ] && { kill -0 -- "-$pid" 2>/dev/null || kill -0 "$pid" 2>/dev/null; }
}

# stack_signal SIGNAL NAME: send SIGNAL to NAME's whole process group.
stack_signal() {
    local pid="${STACK_PIDS[$2]:-}"
    [ -n "$pid" ] || return 0
    kill "-$1" -- "-$pid" 2>/dev/null || kill "-$1" "$pid" 2>/dev/null || true
}

# stack_stop NAME...: SIGINT each process group, wait up to 5 s, then SIGKILL what is left.
# Returns non-zero (and says so) if anything still runs after that.
stack_stop() {
    local name left status=0
    for name in "$@"; do stack_signal INT "$name"; done
    for _ in $(seq 50); do
        left=0
        for name in "$@"; do
            if stack_alive "$name"; then left=1; fi
        done
        [ "$left" = 0 ] && break
        sleep 0.1
    done
    for name in "$@"; do
        [ -n "${STACK_PIDS[$name]:-}" ] || continue
        if stack_alive "$name"; then
            echo "$name did not stop: killing it" >&2
            stack_signal KILL "$name"
            for _ in $(seq 20); do stack_alive "$name" || break; sleep 0.1; done
        fi
        wait "${STACK_PIDS[$name]}" 2>/dev/null || true
        if stack_alive "$name"; then
            echo "$name (process group ${STACK_PIDS[$name]}) is STILL RUNNING" >&2
            status=1
        else
            unset "STACK_PIDS[$name]"
        fi
    done
    return "$status"
}

# stack_stop_all: the motor first, then the other nodes, then the recorder (it records the
# stop) and the emulated boards (hardware outlives the nodes that talk to it). Says "all nodes
# stopped" only when nothing it started still runs; returns non-zero otherwise.
stack_stop_all() {
    local name others=() status=0
    # Nothing may cut the stop short: not a failing echo (a reader gone), not errexit.
    set +e
    trap - INT TERM
    stack_stop stepper_pfm || status=1
    for name in "${!STACK_PIDS[@]}"; do
        case "$name" in stepper_pfm|recorder|emulator|firmware) ;; *) others+=("$name") ;; esac
    done
    if [ "${#others[@]}" -gt 0 ]; then stack_stop "${others[@]}" || status=1; fi
    stack_stop recorder emulator firmware || status=1
    if [ "$status" = 0 ]; then
        echo "all nodes stopped"
    else
        echo "NOT all nodes stopped: see above" >&2
    fi
    return "$status"
}

# stack_trap_interrupt: on Ctrl-C or SIGTERM, stop everything (motor first) and exit 130.
stack_trap_interrupt() {
    trap '' PIPE  # a closed output (the caller died) must not kill us before the stop
    trap 'echo "interrupted: stopping the motor first" >&2; stack_stop_all; exit 130' INT TERM
}

# stack_exit_text STATUS: how a process ended, in words.
stack_exit_text() {
    if [ "$1" -gt 128 ]; then
        echo "was killed by signal $(( $1 - 128 )) ($(kill -l "$(( $1 - 128 ))" 2>/dev/null))"
    else
        echo "exited with status $1"
    fi
}

# stack_running [EXCEPT]: true while every process started (but EXCEPT) is alive. Otherwise
# sets STACK_DEAD to the first that is not and STACK_DEATH to how it ended, forgets it, and
# returns 1.
stack_running() {
    local name status
    for name in "${!STACK_PIDS[@]}"; do
        [ "$name" != "${1:-}" ] || continue
        if ! kill -0 "${STACK_PIDS[$name]}" 2>/dev/null; then
            status=0
            wait "${STACK_PIDS[$name]}" 2>/dev/null || status=$?
            STACK_DEAD="$name"
            STACK_DEATH="$(stack_exit_text "$status")"
            unset "STACK_PIDS[$name]"
            return 1
        fi
    done
}

# stack_watch TOOL: wait for TOOL (started with stack_start) to end while every other process
# runs. Returns 0 with STACK_STATUS set to TOOL's exit status; if another process ends first,
# says which and how and returns 1 (TOOL still runs: stack_stop_all ends it).
stack_watch() {
    local tool="$1"
    while kill -0 "${STACK_PIDS[$tool]}" 2>/dev/null; do
        if ! stack_running "$tool"; then
            echo "$STACK_DEAD $STACK_DEATH while $tool was running: stopping the motor and" \
                "the rest (see $STACK_OUT/logs/$STACK_DEAD.log)" >&2
            return 1
        fi
        sleep 0.2
    done
    STACK_STATUS=0
    wait "${STACK_PIDS[$tool]}" || STACK_STATUS=$?
    unset "STACK_PIDS[$tool]"
}

# stack_report_failures: print the log head of any node that failed; false if one did.
stack_report_failures() {
    local name failed=0
    for name in "${STACK_NODES[@]}" buoy recorder mission; do
        [ -n "$name" ] || continue
        if grep -q "FATAL\|Traceback" "$STACK_OUT/logs/$name.log" 2>/dev/null; then
            echo "$name failed: see $STACK_OUT/logs/$name.log" >&2
            sed -n '1,20p' "$STACK_OUT/logs/$name.log" >&2
            failed=1
        fi
    done
    return "$failed"
}
