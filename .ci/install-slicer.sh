#!/bin/sh
# Install Debian's prusa-slicer for tests/test_slicer.py (stacked.3mf sliced by a real slicer:
# the G-code's height and extruded volume against the stack's). Idempotent: does nothing when
# prusa-slicer is already on PATH. Needs root and access to Debian's package registry.
set -eu
if command -v prusa-slicer >/dev/null 2>&1; then
    echo "install-slicer: prusa-slicer already installed ($(command -v prusa-slicer))"
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends prusa-slicer
command -v prusa-slicer
