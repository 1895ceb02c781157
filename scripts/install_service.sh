#!/usr/bin/env bash
# Write the systemd units that run one buoy unattended, started at boot (usage below, or --help).
set -euo pipefail
caller_domain="${ROS_DOMAIN_ID:-}"   # before env.sh picks one of its own
source "$(dirname "$0")/lib/env.sh"

usage() {
    cat >&2 <<'EOF_USAGE'
Write the systemd units of one buoy: the buoy (five nodes, or --one-process), its recorder
(one bag per cast) and its mission node, grouped by a target.

  scripts/install_service.sh --namespace NS --params P.yaml [--mission M.yaml] [--one-process]
      [--no-sim-plant] [--out DIR] [--state-dir DIR] [--data-dir DIR] [--bags DIR]
      [--user USER] [--domain-id N] [--unit-dir DIR] [--enable]

Units: tether-NS-buoy.service (scripts/start_buoy.sh --no-recorder --no-mission),
tether-NS-recorder.service, tether-NS-mission.service, tether-NS.target (Wants all three;
WantedBy multi-user.target). Restart=on-failure with a back-off, output to the journal
(journalctl -u 'tether-NS-*'), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DOMAIN_ID=N
(default: $ROS_DOMAIN_ID, else 0). `systemctl stop tether-NS.target` stops the mission, then
the buoy (SIGINT to start_buoy.sh: the motor first), then the recorder.
--out DIR: the buoy's folder (default /var/lib/tether_mpc/NS): service/params.yaml (the
  parameters, checked and written here: run this again after changing P.yaml), and the
  defaults state/ (--state-dir), data/ (--data-dir), bags/ (--bags).
--mission M.yaml is checked and referenced by its absolute path (its casts may be files
  next to it). --user USER runs the units as USER (default: the user running this, or
  SUDO_USER). --unit-dir DIR: where the units go (default /etc/systemd/system); a folder
  systemd does not read units from gets them all the same, and the commands that install them.
  Nothing is written (neither units nor service/params.yaml) unless parameters and mission pass.
--enable: systemctl daemon-reload and enable tether-NS.target, where systemd runs.
EOF_USAGE
    exit 2
}

fail() { echo "install_service.sh: $*" >&2; exit 2; }
namespace="" params="" mission="" one_process=0 no_sim_plant=0 out="" state_dir="" data_dir=""
bags="" user="${SUDO_USER:-$(id -un)}" domain="${caller_domain:-0}"
unit_dir=/etc/systemd/system enable=0
while [ $# -gt 0 ]; do
    case "$1" in
        --namespace) namespace="${2:?--namespace needs a name}"; shift 2 ;;
        --params) params="${2:?--params needs a file}"; shift 2 ;;
        --mission) mission="${2:?--mission needs a file}"; shift 2 ;;
        --one-process) one_process=1; shift ;;
        --no-sim-plant) no_sim_plant=1; shift ;;
        --out) out="${2:?--out needs a folder}"; shift 2 ;;
        --state-dir) state_dir="${2:?--state-dir needs a folder}"; shift 2 ;;
        --data-dir) data_dir="${2:?--data-dir needs a folder}"; shift 2 ;;
        --bags) bags="${2:?--bags needs a folder}"; shift 2 ;;
        --user) user="${2:?--user needs a name}"; shift 2 ;;
        --domain-id) domain="${2:?--domain-id needs a number}"; shift 2 ;;
        --unit-dir) unit_dir="${2:?--unit-dir needs a folder}"; shift 2 ;;
        --enable) enable=1; shift ;;
        -h|--help) usage ;;
        *) echo "install_service.sh: unknown argument $1" >&2; usage ;;
    esac
done
[ -n "$namespace" ] || fail "--namespace is required"
[[ "$namespace" =~ ^[A-Za-z][A-Za-z0-9_]{0,62}$ ]] ||
    fail "namespace $namespace: a letter, then letters, digits or _ (one level, no /)"
[ -n "$params" ] || fail "--params is required"
[ -f "$params" ] || fail "no parameter file $params"
[ -z "$mission" ] || [ -f "$mission" ] || fail "no mission file $mission"
[[ "$domain" =~ ^[0-9]+$ ]] && [ "$domain" -le 232 ] || fail "--domain-id $domain: 0 .. 232"
id -u "$user" >/dev/null 2>&1 || fail "no user $user"

absolute_file() { echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
absolute_dir() { mkdir -p "$1" && (cd "$1" && pwd); }
params="$(absolute_file "$params")"
[ -z "$mission" ] || mission="$(absolute_file "$mission")"
# The folders' absolute paths, none made yet: nothing is written until every check has passed.
out="$(realpath -ms -- "${out:-/var/lib/tether_mpc/$namespace}")"
state_dir="$(realpath -ms -- "${state_dir:-$out/state}")"
data_dir="$(realpath -ms -- "${data_dir:-$out/data}")"
bags="$(realpath -ms -- "${bags:-$out/bags}")"
unit_dir="$(realpath -ms -- "$unit_dir")"

tether_select_executables || exit 1
for name in recorder mission; do
    [ -x "$TETHER_LIB/$name" ] || { echo "install_service.sh: no $name executable in" \
        "$TETHER_LIB" >&2; exit 1; }
done
yaml_text() { local q="'"; echo "'${1//$q/$q$q}'"; }
# The parameters the recorder and the mission node run with, checked as the nodes check them,
# then the mission against them: both in a scratch folder, so that a refusal leaves an installed
# buoy's service/params.yaml (which its units read at every restart) as it was.
checked="$(mktemp -d)" || fail "cannot make a scratch folder: nothing written"
new=""
trap 'rm -rf -- "$checked" "$new"' EXIT
"$TETHER_PY" -m tether_mpc.tools.prepare --out "$checked" --params "$params" \
    --set "/**.state_dir=$(yaml_text "$state_dir")" --set recorder.split=cast \
    --set "recorder.output=$(yaml_text "$bags")" \
    --set "mission.mission_file=$(yaml_text "$mission")" \
    --set "mission.data_dir=$(yaml_text "$data_dir")" >/dev/null ||
    fail "parameters refused (above): nothing written"
if [ -n "$mission" ]; then
    "$TETHER_PY" - "$mission" "$checked/params.yaml" <<'PY' || fail "mission refused: nothing written"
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
fi

out="$(absolute_dir "$out")" || fail "cannot make $out"
state_dir="$(absolute_dir "$state_dir")" || fail "cannot make $state_dir"
data_dir="$(absolute_dir "$data_dir")" || fail "cannot make $data_dir"
bags="$(absolute_dir "$bags")" || fail "cannot make $bags"
mkdir -p "$out/logs" "$out/service"
# In a folder of its own: start_buoy.sh writes its own run's parameters into $out. Replaced by a
# rename in that folder: a unit (re)starting meanwhile reads the old file or the new, never half.
new="$(mktemp "$out/service/.params.yaml.XXXXXX")"
cp --preserve=mode "$checked/params.yaml" "$new"
mv -f "$new" "$out/service/params.yaml"
new=""
if [ "$(id -u)" = 0 ] && [ "$user" != root ]; then
    chown -R "$user" "$out" "$state_dir" "$data_dir" "$bags"
fi

unit="tether-$namespace"
buoy_options=(--namespace "$namespace" --params "$out/service/params.yaml" --out "$out"
              --state-dir "$state_dir" --no-recorder --no-mission --log-stdout)
[ "$one_process" = 0 ] || buoy_options+=(--one-process)
[ "$no_sim_plant" = 0 ] || buoy_options+=(--no-sim-plant)
node_args="--ros-args --params-file $out/service/params.yaml -r __ns:=/$namespace"

# common DESCRIPTION IDENTIFIER [UNIT_LINES]: the [Unit] and [Service] lines every unit of the
# buoy has (UNIT_LINES: its order among them, one line or more).
common() {
    cat <<EOF_UNIT
[Unit]
Description=$1
Documentation=file://$TETHER_ROOT/README.md
PartOf=$unit.target
After=network.target
${3:-}
StartLimitIntervalSec=600
StartLimitBurst=5

[Service]
Type=simple
User=$user
WorkingDirectory=$out
Environment=ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
Environment=ROS_DOMAIN_ID=$domain
Environment=PYTHONUNBUFFERED=1
EOF_UNIT
    if [ "$TETHER_MODE" = ros2 ]; then
        # The sourced ROS 2 install the executables come from.
        local name
        for name in PATH PYTHONPATH LD_LIBRARY_PATH AMENT_PREFIX_PATH ROS_DISTRO ROS_VERSION \
            ROS_PYTHON_VERSION RMW_IMPLEMENTATION; do
            [ -z "${!name:-}" ] || echo "Environment=\"$name=${!name}\""
        done
    fi
    cat <<EOF_UNIT
StandardOutput=journal
StandardError=journal
SyslogIdentifier=$2
Restart=on-failure
RestartSec=10
# Status 2: refused parameters or a second node of that name; restarting cannot help.
RestartPreventExitStatus=2
EOF_UNIT
}

staging="$unit_dir"
if ! mkdir -p "$unit_dir" 2>/dev/null || [ ! -w "$unit_dir" ]; then
    staging="$out/units"
    mkdir -p "$staging"
fi
{
    common "tether_mpc buoy $namespace: the winch's nodes" "$unit-buoy"
    cat <<EOF_UNIT
ExecStart=$TETHER_ROOT/scripts/start_buoy.sh ${buoy_options[*]}
# systemctl stop: SIGINT to start_buoy.sh alone, which stops the motor first, then the rest;
# whatever is left after TimeoutStopSec is killed. Ctrl-C's status 130 is a clean stop.
KillSignal=SIGINT
KillMode=mixed
TimeoutStopSec=45
SuccessExitStatus=130

[Install]
WantedBy=$unit.target
EOF_UNIT
} >"$staging/$unit-buoy.service"
{
    # Started before the buoy (it hears everything), stopped after it (it records the stop).
    common "tether_mpc buoy $namespace: recorder, one bag per cast" "$unit-recorder" \
        "Before=$unit-buoy.service"
    cat <<EOF_UNIT
ExecStart=$TETHER_LIB/recorder $node_args
# SIGINT closes the bag; status 3 (a bag that cannot be written) restarts it after RestartSec.
KillSignal=SIGINT
TimeoutStopSec=20

[Install]
WantedBy=$unit.target
EOF_UNIT
} >"$staging/$unit-recorder.service"
{
    # Started after the buoy, stopped before it. Its slots are wall-clock UTC: it waits for the
    # clock's sync, where a service provides time-sync.target (systemd-time-wait-sync.service,
    # chrony-wait.service); without one the target is reached at once.
    common "tether_mpc buoy $namespace: mission" "$unit-mission" "After=$unit-buoy.service
After=time-sync.target
Wants=time-sync.target"
    cat <<EOF_UNIT
ExecStart=$TETHER_LIB/mission $node_args
KillSignal=SIGINT
TimeoutStopSec=20

[Install]
WantedBy=$unit.target
EOF_UNIT
} >"$staging/$unit-mission.service"
cat >"$staging/$unit.target" <<EOF_UNIT
[Unit]
Description=tether_mpc buoy $namespace: winch, recorder and mission
Documentation=file://$TETHER_ROOT/README.md
Wants=$unit-recorder.service $unit-buoy.service $unit-mission.service

[Install]
WantedBy=multi-user.target
EOF_UNIT
echo "install_service: wrote $staging/$unit.target and $unit-{buoy,recorder,mission}.service"
echo "  parameters $out/service/params.yaml; state $state_dir; data $data_dir; bags $bags"
[ -z "$mission" ] || echo "  mission $mission"

# systemd_folder DIR: true if the system manager reads units from DIR (systemd.unit(5)); not a
# user's folder either: these units are system units (User=, WantedBy=multi-user.target).
systemd_folder() {
    local dir folder
    dir="$(realpath -m -- "$1")"
    for folder in /etc/systemd/system /run/systemd/system /usr/local/lib/systemd/system \
        /usr/lib/systemd/system /lib/systemd/system; do
        [ "$(realpath -m -- "$folder")" != "$dir" ] || return 0
    done
    return 1
}
start="systemctl daemon-reload && systemctl enable --now $unit.target"
install_dir="$unit_dir"
systemd_folder "$unit_dir" || install_dir=/etc/systemd/system
if [ "$staging" != "$install_dir" ]; then
    # Units where systemd does not look start nothing: say how to put them where it does.
    if [ "$staging" != "$unit_dir" ]; then
        echo "install_service: cannot write $unit_dir: as root, run:"
    else
        [ "$enable" = 0 ] || not_enabled=": not enabled"
        echo "install_service: systemd does not read units from $unit_dir${not_enabled:-}:" \
            "to install them, as root, run:"
    fi
    echo "  cp $staging/$unit.target $staging/$unit-*.service $install_dir/"
    echo "  $start"
elif [ "$enable" = 1 ]; then
    if [ ! -d /run/systemd/system ]; then
        echo "install_service: systemd is not running here: not enabled. Where it runs:"
        echo "  $start"
    elif [ "$(id -u)" != 0 ]; then
        echo "install_service: not root: not enabled. As root, run:"
        echo "  $start"
    else
        systemctl daemon-reload
        systemctl enable "$unit.target"
        echo "install_service: enabled; start it now with: systemctl start $unit.target"
    fi
else
    echo "To start it at boot: $start"
fi
