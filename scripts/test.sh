#!/usr/bin/env bash
# Run the whole test suite. Creates .venv on first use (pinned requirements), then runs pytest.
# Extra arguments go to pytest, e.g. scripts/test.sh -k trajectory
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"
ensure_venv test.txt
cd "$TETHER_ROOT"
exec "$TETHER_VENV/bin/python" -m pytest test "$@"
