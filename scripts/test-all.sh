#!/usr/bin/env bash
# Runs every test of rtflight from a fresh clone: installs what the tests need (Debian
# packages: socat for the serial-link tests, gpsd and gpsd-clients (gpsfake) for the gpsd tests, systemd (systemd-analyze) for the service unit's test, rt-tests and stress-ng for the latency
# benchmark's baselines; pymavlink, pyserial and MAVSDK (the `mavsdk` wheel, which bundles
# MAVSDK's C++ core) from PyPI into the git-ignored .venv for the wire and ground-station
# tests' far end, and pyulog, the flight-log tests' reader), checks formatting and clippy's lints, builds every process binary, then
# runs the whole test suite. Used by README's test command and by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
apt_install() {
    command -v apt-get >/dev/null 2>&1 || return 1
    $SUDO apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@"
}

# Required: the wire tests run against these peers, and fail without them.
required=()
command -v socat >/dev/null 2>&1 || required+=(socat)
# gpsd and gpsfake: the gpsd sensor tests' peers (Debian's, not ours).
{ [ -x /usr/sbin/gpsd ] || command -v gpsd >/dev/null 2>&1; } || required+=(gpsd)
command -v gpsfake >/dev/null 2>&1 || required+=(gpsd-clients)
# systemd-analyze: checks the unit `rtflight service` writes.
command -v systemd-analyze >/dev/null 2>&1 || required+=(systemd)
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || required+=(python3-venv)
if [ ${#required[@]} -gt 0 ]; then
    apt_install "${required[@]}" || {
        echo "test-all: cannot install ${required[*]} (needed by the MAVLink wire, gpsd and service tests)" >&2
        exit 1
    }
fi
if ! .venv/bin/python -c 'import pymavlink, serial, mavsdk, pyulog; assert mavsdk.__version__ == "4.1.0"' >/dev/null 2>&1; then
    [ -x .venv/bin/pip ] || python3 -m venv .venv
    .venv/bin/pip install -q --disable-pip-version-check \
        'pymavlink==2.4.50' 'pyserial==3.5' 'mavsdk==4.1.0' 'pyulog==1.3.0' || {
        echo "test-all: cannot install pymavlink, pyserial, mavsdk and pyulog from PyPI into .venv (needed by the MAVLink wire, ground-station and flight-log tests)" >&2
        exit 1
    }
fi

# Optional: without them the latency benchmark labels its built-in baseline instead.
optional=()
command -v cyclictest >/dev/null 2>&1 || optional+=(rt-tests)
command -v stress-ng >/dev/null 2>&1 || optional+=(stress-ng)
if [ ${#optional[@]} -gt 0 ]; then
    apt_install "${optional[@]}" \
        || echo "test-all: could not install ${optional[*]}; the latency benchmark labels its built-in baseline instead"
fi

# The declared lints are enforced: formatting, and clippy with warnings as errors.
cargo fmt --all --check
cargo clippy --profile ci --workspace --all-targets -- -D warnings

# The stack's process binaries must exist before the integration tests launch them.
cargo build --profile ci --workspace --bins
cargo test --profile ci --workspace
