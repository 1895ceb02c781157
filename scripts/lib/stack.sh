# Start and stop the nodes of one buoy's stack as separate processes; sourced by the scripts
# after env.sh. The caller sets STACK_OUT (run folder) and STACK_NAMESPACE (may be empty).
# shellcheck shell=bash

STACK_NODES=(sim_plant stepper_pfm depth_sensor dmc_controller trajectory_publisher)
declare -A STACK_PIDS=()
STACK_ARGS=() STACK_NAMESPACE="" STACK_OUT=""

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
    mkdir -p "$STACK_OUT"
    STACK_OUT="$(cd "$STACK_OUT" && pwd)"
}

# stack_prepare ARGS...: check and write STACK_OUT/params.yaml (python -m tether_mpc.stack
# arguments, after STACK_ARGS); sets STACK_DURATION (the cast's length, s) and STACK_BAG (default
# STACK_OUT/bag). Exits 2 on bad input, before anything starts.
stack_prepare() {
    mkdir -p "$STACK_OUT/logs"
    tether_select_executables || exit 1
    # The cast starts once the controller, the recorder and the monitor listen (as many as run).
    local listeners=$(( 1 + ${STACK_RECORD:-1} + ${STACK_MONITOR:-0} ))
    STACK_BAG="${STACK_BAG:-$STACK_OUT/bag}"
    # Through the parameter file: a -p on the command line does not override a node's own
    # section of a --params-file.
    local boards=()
    if [ "${STACK_EMULATE:-0}" = 1 ]; then
        # The firmware emulator's boards replace sim_plant; the nodes use the serial path.
        mkdir -p "$STACK_OUT/dev"
        boards=(--set "stepper_pfm.port=$STACK_OUT/dev/stepper"
                --set "depth_sensor.port=$STACK_OUT/dev/sensor")
        STACK_NODES=("${STACK_NODES[@]/sim_plant/}")
    fi
    STACK_DURATION="$("$TETHER_PY" -m tether_mpc.stack --out "$STACK_OUT" "${STACK_ARGS[@]}" "$@" \
        --set "trajectory_publisher.wait_for_subscribers=$listeners" \
        --set "recorder.output=$STACK_BAG" "${boards[@]}")" || exit 2
    STACK_ROS_ARGS=(--ros-args --params-file "$STACK_OUT/params.yaml")
    if [ -n "${STACK_NAMESPACE:-}" ]; then
        STACK_ROS_ARGS+=(-r "__ns:=/${STACK_NAMESPACE#/}")
    fi
}

# stack_start NAME [ARGS...]: start one executable in its own session (a Ctrl-C at the
# terminal reaches only the script, which stops the nodes in a safe order).
stack_start() {
    local name="$1"; shift
    tether_argv "$name"
    setsid "${TETHER_ARGV[@]}" "$@" >"$STACK_OUT/logs/$name.log" 2>&1 &
    STACK_PIDS[$name]=$!
    echo "started $name (pid $!): ${TETHER_ARGV[*]} $*"
}

# stack_start_nodes: the recorder first (into STACK_BAG, replaced; none if STACK_RECORD=0), so
# that it hears everything, then the nodes.
stack_start_nodes() {
    local name
    echo "ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" \
        "namespace=/${STACK_NAMESPACE#/} logs in $STACK_OUT/logs"
    if [ "${STACK_RECORD:-1}" = 1 ]; then
        rm -rf "$STACK_BAG"
        stack_start recorder "${STACK_ROS_ARGS[@]}"
        sleep 0.5  # the recorder's subscriptions exist before the first message is sent
    fi
    if [ "${STACK_EMULATE:-0}" = 1 ]; then
        setsid "$TETHER_PY" -m tether_mpc.emulator --params "$STACK_OUT/params.yaml" \
            --stepper "$STACK_OUT/dev/stepper" --sensor "$STACK_OUT/dev/sensor" \
            >"$STACK_OUT/logs/emulator.log" 2>&1 &
        STACK_PIDS[emulator]=$!
        echo "started the board emulator (pid $!): $STACK_OUT/dev/stepper, $STACK_OUT/dev/sensor"
    fi
    for name in "${STACK_NODES[@]}"; do
        [ -n "$name" ] && stack_start "$name" "${STACK_ROS_ARGS[@]}"
    done
}

# stack_stop NAME...: SIGINT each, wait up to 5 s, then SIGKILL what is left.
stack_stop() {
    local name pid left
    for name in "$@"; do
        pid="${STACK_PIDS[$name]:-}"
        if [ -n "$pid" ]; then kill -INT "$pid" 2>/dev/null || true; fi
    done
    for _ in $(seq 50); do
        left=0
        for name in "$@"; do
            pid="${STACK_PIDS[$name]:-}"
            if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then left=1; fi
        done
        [ "$left" = 0 ] && break
        sleep 0.1
    done
    for name in "$@"; do
        pid="${STACK_PIDS[$name]:-}"
        [ -n "$pid" ] || continue
        if kill -0 "$pid" 2>/dev/null; then
            echo "$name did not stop: killing it" >&2
            kill -KILL "$pid" 2>/dev/null || true
        fi
        wait "$pid" 2>/dev/null || true
        unset "STACK_PIDS[$name]"
    done
}

# The motor first, then the other nodes, then the recorder (it records the stop) and the
# emulated boards (hardware outlives the nodes that talk to it).
stack_stop_all() {
    local name others=()
    # Nothing may cut the stop short: not a failing echo (a reader gone), not errexit.
    set +e
    trap - INT TERM
    stack_stop stepper_pfm
    for name in "${!STACK_PIDS[@]}"; do
        case "$name" in recorder|emulator) ;; *) others+=("$name") ;; esac
    done
    [ "${#others[@]}" = 0 ] || stack_stop "${others[@]}"
    stack_stop recorder emulator
    echo "all nodes stopped"
}

# stack_trap_interrupt: on Ctrl-C or SIGTERM, stop everything (motor first) and exit 130.
stack_trap_interrupt() {
    trap '' PIPE  # a closed output (the caller died) must not kill us before the stop
    trap 'echo "interrupted: stopping the motor first" >&2; stack_stop_all; exit 130' INT TERM
}

# stack_running: true while every node of the stack is alive; names the first dead one.
stack_running() {
    local name
    for name in "${STACK_NODES[@]}"; do
        [ -n "$name" ] || continue
        if ! kill -0 "${STACK_PIDS[$name]}" 2>/dev/null; then
            STACK_DEAD="$name"
            return 1
        fi
    done
}

# stack_report_failures: print the log head of any node that failed; false if one did.
stack_report_failures() {
    local name failed=0
    for name in "${STACK_NODES[@]}"; do
        [ -n "$name" ] || continue
        if grep -q "FATAL\|Traceback" "$STACK_OUT/logs/$name.log" 2>/dev/null; then
            echo "$name failed: see $STACK_OUT/logs/$name.log" >&2
            sed -n '1,20p' "$STACK_OUT/logs/$name.log" >&2
            failed=1
        fi
    done
    return "$failed"
}
