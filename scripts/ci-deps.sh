#!/usr/bin/env bash
# Installs what the multi-process tests need beyond the Rust toolchain: gpsd and its clients
# (the NMEA end-to-end test starts gpsd on loopback). Called by .ci/run; idempotent.
set -euo pipefail
if command -v gpsd >/dev/null && command -v gpspipe >/dev/null; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends gpsd gpsd-clients >/dev/null
command -v gpsd >/dev/null && command -v gpspipe >/dev/null
