#!/usr/bin/env bash
# Send a depth command, a cast plan or a tare to a running stack.
#
#   scripts/send.sh [--namespace NS] (--depth M | --cast CAST.yaml | --tare) [--wait]
#
# --wait prints the cast state until the new plan is done. Use the stack's ROS_DOMAIN_ID.
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

args=() namespace=""
while [ $# -gt 0 ]; do
    case "$1" in
        --namespace) namespace="${2:?--namespace needs a name}"; shift 2 ;;
        -h|--help) sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
        *) args+=("$1"); shift ;;
    esac
done
tether_select_executables
tether_argv winch_command
ros_args=()
[ -n "$namespace" ] && ros_args=(--ros-args -r "__ns:=/${namespace#/}")
exec "${TETHER_ARGV[@]}" "${args[@]}" "${ros_args[@]}"
