#!/usr/bin/env bash
# Test dependencies from outside cargo, installed by .ci/run before the build. One block per
# tool; each installs only when missing.
set -euo pipefail

# recorder: PyPI's mcap package with its protobuf support (Google's protobuf runtime), the
# independent reader that recorder/tests/record_replay.rs runs (scripts/check_mcap.py).
if ! python3 -c "import mcap, mcap_protobuf" 2>/dev/null; then
    python3 -m pip install --quiet mcap mcap-protobuf-support ||
        python3 -m pip install --quiet --break-system-packages mcap mcap-protobuf-support
fi

# nmea: gpsd and its clients (the NMEA end-to-end test starts gpsd on loopback).
if ! { command -v gpsd >/dev/null && command -v gpspipe >/dev/null; }; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends gpsd gpsd-clients >/dev/null
    command -v gpsd >/dev/null && command -v gpspipe >/dev/null
fi

# recording: the iceoryx2 CLI at the bus's version (tests/tests/iox2_cli.rs runs
# `iox2 service record|replay` on our services). Built from crates.io, ≈ 5 min on 2 cores.
if ! iox2 --version 2>/dev/null | grep -q "0\.10\.0"; then
    cargo install --quiet --locked iceoryx2-cli --version 0.10.0
fi
