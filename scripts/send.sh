#!/usr/bin/env bash
# Send a depth command, a cast plan, a tare or an operator stop to a running stack.
#
#   scripts/send.sh [--namespace NS] (--depth M | --cast CAST.yaml | --tare | --stop | --release)
#       [--wait] [--timeout S]
#
# Exit 0 only when the node that takes the command confirmed it (on command_result); 1 when it
# refused, nobody listened or no answer came within --timeout (default 10 s). --wait prints
# the cast state until the new plan is done (exit 1 if the planner goes away first).
# Use the stack's ROS_DOMAIN_ID.
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

args=() namespace=""
while [ $# -gt 0 ]; do
    case "$1" in
        --namespace) namespace="${2:?--namespace needs a name}"; shift 2 ;;
        -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
        *) args+=("$1"); shift ;;
    esac
done
tether_select_executables
tether_argv winch_command
ros_args=()
[ -n "$namespace" ] && ros_args=(--ros-args -r "__ns:=/${namespace#/}")
exec "${TETHER_ARGV[@]}" "${args[@]}" "${ros_args[@]}"
