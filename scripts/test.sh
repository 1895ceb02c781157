#!/usr/bin/env bash
# Run the test suite, whole or fast (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF'
Run the test suite. Creates .venv on first use (pinned requirements), then runs pytest.

  scripts/test.sh [--fast] [PYTEST_ARGUMENT]...

With no option: every test (the core, the linters, the colcon build, and the tests that
start real node processes over DDS, in real time; a few minutes).
--fast: only the tests that start no ROS 2 process, run no linter and no colcon build
(pytest -m "not ros and not slow and not linter"; seconds): the loop while editing.
Every other argument goes to pytest, e.g. scripts/test.sh --fast -k trajectory, or
scripts/test.sh -m linter. The markers (ros, slow, linter, ...) are declared in pytest.ini.
EOF
    exit "$1"
}

selection=()
case "${1:-}" in
    --fast) selection=(-m 'not ros and not slow and not linter'); shift ;;
    -h|--help) usage 0 ;;
esac
ensure_venv test.txt
# The shore tests start a real Mosquitto broker (docs/ashore.md): root installs it once.
ensure_mosquitto 'the shore tests' || exit 1
# The firmware tests build the board firmware and run it under simavr (Debian packages).
ensure_firmware_tools 'the firmware tests' || exit 1
cd "$TETHER_ROOT"
exec "$TETHER_VENV/bin/python" -m pytest test "${selection[@]}" "$@"
