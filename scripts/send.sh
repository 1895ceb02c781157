#!/usr/bin/env bash
# Send one command to a running stack and wait for its answer (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF'
Send a depth command, a cast plan, a tare, an operator stop or a mission to a running stack,
and wait for the answer of the node that takes it (on command_result).

  scripts/send.sh [--namespace NS] (--depth M | --cast CAST.yaml | --tare | --stop | --release
                  | --mission MISSION.yaml | --stop-mission | --mission-state) [--wait]
                  [--timeout S]

--mission checks the mission file (its cast files inlined) and sends it to the mission node;
--stop-mission ends the running mission after its current cast; --mission-state prints the
mission node's mission_state (JSON: state, next slot and time, the cast under way, the last
result, counts) and sends nothing.

Exit 0 only when the node that takes the command confirmed it; 1 when it refused, nobody
listened or no answer came within --timeout (default 10 s). --wait prints the cast state
until the new plan is done (exit 1 if the planner goes away first). Use the stack's
ROS_DOMAIN_ID.
EOF
    exit 2
}

args=() namespace=""
while [ $# -gt 0 ]; do
    case "$1" in
        --namespace) namespace="${2:?--namespace needs a name}"; shift 2 ;;
        -h|--help) usage ;;
        *) args+=("$1"); shift ;;
    esac
done
tether_select_executables
tether_argv winch_command
ros_args=()
[ -n "$namespace" ] && ros_args=(--ros-args -r "__ns:=/${namespace#/}")
exec "${TETHER_ARGV[@]}" "${args[@]}" "${ros_args[@]}"
