# Sourced by every script in scripts/: repo paths, the project venv, and safe ROS 2 defaults.
# Inputs (all optional, from the environment): TETHER_VENV (the venv, default .venv at the
# repository root), ROS_AUTOMATIC_DISCOVERY_RANGE (default LOCALHOST) and ROS_DOMAIN_ID
# (default one of 100..199 picked from the script's pid), both exported. Sets TETHER_ROOT (the
# repository) and TETHER_VENV; tether_select_executables sets TETHER_MODE, TETHER_LIB and
# TETHER_PY, tether_argv sets TETHER_ARGV; ensure_mosquitto installs the broker,
# ensure_debian_packages the Debian packages (TETHER_*_PACKAGES) a script needs. Functions
# return non-zero on failure; none exits.
# shellcheck shell=bash

TETHER_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
TETHER_VENV="${TETHER_VENV:-$TETHER_ROOT/.venv}"

# DDS must not multicast onto the machine's network: keep discovery on this host, and use a
# domain of our own unless the caller chose one.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 100 ))}"

tether_python() {
    # The ROS 2 Jazzy wheels are built for CPython 3.11.
    local candidate
    for candidate in python3.11 python3; do
        if command -v "$candidate" >/dev/null 2>&1 &&
            "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
            echo "$candidate"
            return 0
        fi
    done
    echo "error: Python 3.11 is needed (the ROS 2 Jazzy wheels are built for it)" >&2
    return 1
}

# ensure_venv REQUIREMENTS_FILE: create .venv on first use and (re)install when the pinned
# requirements or the package metadata change.
ensure_venv() {
    local requirements="$TETHER_ROOT/requirements/$1"
    local stamp="$TETHER_VENV/.tether_mpc-$1.sha256"
    local wanted covering
    wanted="$(cat "$TETHER_ROOT"/requirements/*.txt "$TETHER_ROOT/setup.py" | sha256sum | cut -d' ' -f1)"
    # test.txt includes runtime.txt: a venv made for the tests serves the scripts as it is.
    for covering in "$1" test.txt; do
        if [ -f "$TETHER_VENV/.tether_mpc-$covering.sha256" ] && [ -x "$TETHER_VENV/bin/python" ] &&
            [ "$(cat "$TETHER_VENV/.tether_mpc-$covering.sha256")" = "$wanted" ]; then
            return 0
        fi
    done
    local python
    python="$(tether_python)" || return 1
    if [ ! -x "$TETHER_VENV/bin/python" ]; then
        echo "Creating $TETHER_VENV ..." >&2
        "$python" -m venv "$TETHER_VENV" || return 1
    fi
    echo "Installing $1 into $TETHER_VENV ..." >&2
    "$TETHER_VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r "$requirements" 2> >(grep -v "is ignored: it is neither a file nor a directory" >&2) \
        || return 1
    "$TETHER_VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
        --no-build-isolation -e "$TETHER_ROOT" || return 1
    rm -f "$TETHER_VENV"/.tether_mpc-*.sha256
    echo "$wanted" > "$stamp"
}

# ensure_debian_packages WHY PACKAGE...: make sure these Debian packages are installed: as root,
# install the missing ones (one apt-get update); otherwise say what to run once, naming WHY
# they are needed, and return 1.
ensure_debian_packages() {
    local why="$1" package missing=()
    shift
    for package in "$@"; do
        dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q 'install ok installed' ||
            missing+=("$package")
    done
    [ "${#missing[@]}" = 0 ] && return 0
    if [ "$(id -u)" != 0 ]; then
        echo "error: $why needs ${missing[*]}; run once as root:" \
            "apt-get update && apt-get install -y ${missing[*]}" >&2
        return 1
    fi
    echo "Installing ${missing[*]} ($why needs them) ..." >&2
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" \
        >/dev/null
}

# The Mosquitto broker (the shore link's tests and scripts/broker.sh).
TETHER_BROKER_PACKAGES=(mosquitto)
# libfaketime, with which the clock tests move a node's wall clock (docs/unattended.md).
TETHER_CLOCK_PACKAGES=(faketime)
# What builds the firmware (arduino-mk, the AVR core and toolchain) and runs it under simavr
# (the harness builds against libsimavr and libsimavrparts).
TETHER_FIRMWARE_PACKAGES=(arduino-mk arduino-core-avr gcc-avr avr-libc simavr libsimavr-dev
                          libsimavrparts1 libelf-dev gcc make)

# Headless Chromium and its WebDriver, which the fleet page's browser tests drive.
TETHER_BROWSER_PACKAGES=(chromium chromium-driver)

ensure_mosquitto() { ensure_debian_packages "$1" "${TETHER_BROKER_PACKAGES[@]}"; }
ensure_firmware_tools() { ensure_debian_packages "$1" "${TETHER_FIRMWARE_PACKAGES[@]}"; }

# Which of this package's executables to start: those of a sourced ROS 2 install when it has
# the package (what `ros2 run tether_mpc NAME` would start), otherwise the ones installed into
# the project venv (same lib/ layout). The executable itself, never `ros2 run`: ros2run keeps
# Ctrl-C from its child and leaves it running when it is killed, so a script that started
# `ros2 run` could neither stop its nodes nor tell whether they stopped.
# Sets TETHER_MODE (ros2 or venv), TETHER_LIB (the folder of the executables) and TETHER_PY
# (a python that imports the package).
tether_select_executables() {
    local prefix
    if command -v ros2 >/dev/null 2>&1 && prefix="$(ros2 pkg prefix tether_mpc 2>/dev/null)" &&
        [ -n "$prefix" ]; then
        TETHER_MODE=ros2
        TETHER_LIB="$prefix/lib/tether_mpc"
        TETHER_PY=python3
    else
        ensure_venv runtime.txt || return 1
        TETHER_MODE=venv
        TETHER_LIB="$TETHER_VENV/lib/tether_mpc"
        TETHER_PY="$TETHER_VENV/bin/python"
    fi
}

# tether_argv NAME: set the array TETHER_ARGV to the command that starts executable NAME.
tether_argv() {
    TETHER_ARGV=("$TETHER_LIB/$1")
}
