#!/usr/bin/env bash
# Run the test suite, whole or fast (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF'
Run the test suite. Creates .venv on first use (pinned requirements), then runs pytest.

  scripts/test.sh [--fast] [--under-load] [PYTEST_ARGUMENT]...

With no option: every test (the core, the linters, the colcon build, and the tests that
start real node processes over DDS, in real time; a few minutes).
--fast: only the tests that start no ROS 2 process, run no linter and no colcon build
(pytest -m "not ros and not slow and not linter"; seconds): the loop while editing.
Every other argument goes to pytest, e.g. scripts/test.sh --fast -k trajectory,
scripts/test.sh -m linter, or scripts/test.sh test/test_sim.py (only the files named). The markers (ros, slow, linter, ...) are declared in pytest.ini.
--under-load: a CPU burner busy on one core beside the whole run (ended with it, and after
30 minutes at the most), to see that the process tests hold on a loaded machine: their
deadlines stretch by what the session measures at its start (tether_mpc/stack.py).
EOF
    exit "$1"
}

selection=()
under_load=
while [ $# -gt 0 ]; do
    case "$1" in
        --fast) selection=(-m 'not ros and not slow and not linter'); shift ;;
        --under-load) under_load=1; shift ;;
        -h|--help) usage 0 ;;
        *) break ;;
    esac
done
ensure_venv test.txt
# Debian packages, installed by root once: the shore tests start a real Mosquitto broker
# (docs/ashore.md), the clock tests move a node's clock with libfaketime (docs/unattended.md),
# the firmware tests build the boards' firmware and run it under simavr, the fleet page's tests
# drive a headless Chromium (test/test_fleet_page.py).
ensure_debian_packages 'the shore, clock, firmware and fleet page tests' \
    "${TETHER_BROKER_PACKAGES[@]}" "${TETHER_CLOCK_PACKAGES[@]}" \
    "${TETHER_FIRMWARE_PACKAGES[@]}" "${TETHER_BROWSER_PACKAGES[@]}" || exit 1
cd "$TETHER_ROOT"
# The whole test folder, unless a test file or folder is named (scripts/test.sh test/test_x.py).
folders=(test)
for argument in "$@"; do
    case "$argument" in test/*|./test/*) folders=(); break ;; esac
done
if [ -z "$under_load" ]; then
    exec "$TETHER_VENV/bin/python" -m pytest "${folders[@]}" "${selection[@]}" "$@"
fi
# One core kept busy at normal priority, started before pytest measures the machine.
timeout 1800 python3 -c 'while True: pass' &
burner=$!
trap 'kill "$burner" 2>/dev/null || true' EXIT
echo "Under load: a CPU burner on one core (pid $burner)" >&2
sleep 1
"$TETHER_VENV/bin/python" -m pytest "${folders[@]}" "${selection[@]}" "$@"
