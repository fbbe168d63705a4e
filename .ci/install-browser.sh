#!/bin/sh
# Install Debian's chromium for tests/test_report_browser.py (the report's fold viewer in a
# headless browser). Idempotent: does nothing when a chromium binary is already on PATH.
# Needs root and access to Debian's package registry (CI runs as root).
set -eu
for b in chromium chromium-browser google-chrome; do
    if command -v "$b" >/dev/null 2>&1; then
        echo "install-browser: $b already installed ($(command -v "$b"))"
        exit 0
    fi
done
export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends chromium
command -v chromium
