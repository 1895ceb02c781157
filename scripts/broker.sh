#!/usr/bin/env bash
# Start a local Mosquitto broker for the shore link: TLS, accounts, ACL (usage below, or --help).
set -euo pipefail
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'USAGE'
Start a real Mosquitto 2 broker on 127.0.0.1 for shore_link and the shore tool, until Ctrl-C.

  scripts/broker.sh DIR [--port P] [--buoys b1,b2] [--operators operator] [--readers shore]

Makes in DIR (kept, so the next start reuses it) a CA and a server certificate, one password
per account (DIR/secrets/NAME, mode 0600), the ACL and mosquitto.conf (TLS only, no anonymous
clients), then runs mosquitto. Point shore_link at it with mqtt_port, mqtt_ca_file=DIR/ca.crt
and mqtt_password_file=DIR/secrets/BUOY; the shore tool with --port --ca --user
--password-file (docs/ashore.md). Needs mosquitto: as root this script installs it; otherwise
run once, as root: apt-get update && apt-get install -y mosquitto.
USAGE
    exit "$1"
}

case "${1:-}" in
    ''|-h|--help) usage 2 ;;
esac
ensure_mosquitto 'a local broker' || exit 1
ensure_venv runtime.txt
exec "$TETHER_VENV/bin/python" -m tether_mpc.tools.broker "$@"
