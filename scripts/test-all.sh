#!/usr/bin/env bash
# Runs every test of rtflight from a fresh clone: installs what the tests need (Debian
# packages for the latency benchmark's baselines), builds every process binary, then runs the
# whole test suite. Used by README's test command and by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
command -v cyclictest >/dev/null 2>&1 || need+=(rt-tests)
command -v stress-ng >/dev/null 2>&1 || need+=(stress-ng)
if [ ${#need[@]} -gt 0 ]; then
    if command -v apt-get >/dev/null 2>&1; then
        SUDO=""
        [ "$(id -u)" -eq 0 ] || SUDO="sudo"
        $SUDO apt-get update -qq || true
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" \
            || echo "test-all: could not install ${need[*]}; the latency benchmark labels its built-in baseline instead"
    else
        echo "test-all: no apt-get; the latency benchmark labels its built-in baseline instead of cyclictest"
    fi
fi

# The stack's process binaries must exist before the integration tests launch them.
cargo build --release --workspace --bins
cargo test --release --workspace
