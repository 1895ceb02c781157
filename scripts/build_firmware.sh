#!/usr/bin/env bash
# Build the board firmware for the Arduino Mega 2560, its simavr harness and print their use
# of flash and RAM (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF_USAGE'
Build the board firmware (firmware/tether_board, Debian's arduino-mk) for the Arduino Mega 2560
and the simavr harness that runs it here (firmware/harness); print the flash and RAM use.

  scripts/build_firmware.sh [--role both|stepper|sensor]... [--quiet]

Default: every role. Installs the Debian packages when missing (as root; otherwise says what to
run once). Output: firmware/tether_board/build-mega-ROLE/tether_board.{elf,hex} and
firmware/harness/tether_harness. Only what changed is rebuilt.
EOF_USAGE
    exit 2
}

roles=() quiet=0
while [ $# -gt 0 ]; do
    case "$1" in
        --role) roles+=("${2:?--role needs both, stepper or sensor}"); shift 2 ;;
        --quiet) quiet=1; shift ;;
        -h|--help) usage ;;
        *) echo "build_firmware.sh: unknown argument $1" >&2; usage ;;
    esac
done
[ "${#roles[@]}" -gt 0 ] || roles=(both stepper sensor)
ensure_firmware_tools 'building the firmware' || exit 1

sketch="$TETHER_ROOT/firmware/tether_board"
for role in "${roles[@]}"; do
    case "$role" in both|stepper|sensor) ;; *) echo "build_firmware.sh: no role $role" >&2; exit 2 ;; esac
    log="$sketch/build-mega-$role.log"
    mkdir -p "$sketch/build-mega-$role"
    if ! make -C "$sketch" ROLE="$role" >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        echo "build_firmware: the $role firmware did not build (log: $log)" >&2
        exit 1
    fi
    elf="$sketch/build-mega-$role/tether_board.elf"
    # avr-size's AVR format: "Program: N bytes (x% Full)", "Data: N bytes (y% Full)".
    use="$(avr-size --mcu=atmega2560 -C --format=avr "$elf" |
        awk '/^Program:/ { p = $2 " B flash (" $4 ")" } /^Data:/ { d = $2 " B RAM (" $4 ")" }
             END { gsub(/\(\(/, "(", p); gsub(/\(\(/, "(", d); print p ", " d }')"
    [ "$quiet" = 1 ] || echo "firmware $role: $elf: $use of the ATmega2560's 256 KB flash / 8 KB RAM"
done

harness="$TETHER_ROOT/firmware/harness"
if [ ! -x "$harness/tether_harness" ] || [ "$harness/tether_harness.c" -nt "$harness/tether_harness" ]; then
    gcc -std=gnu11 -O2 -Wall -Wextra -I/usr/include/simavr -o "$harness/tether_harness" \
        "$harness/tether_harness.c" -lsimavr -lsimavrparts -lelf -lpthread -lutil || {
        echo "build_firmware: the simavr harness did not build" >&2; exit 1; }
fi
[ "$quiet" = 1 ] || echo "harness: $harness/tether_harness"
