#!/usr/bin/env bash
# Debian's headless-capable Chromium for the browser tests (three.js exports, the editor's
# end-to-end tests), driven by Playwright with executable_path=/usr/bin/chromium: Playwright's
# own browser download is never used. Idempotent: with chromium present it only says so.
#
#   scripts/install-chromium.sh          install it if missing (as root, apt), else say how
#   scripts/install-chromium.sh --check  only report; exit 1 if it is missing
set -euo pipefail

CHROMIUM=/usr/bin/chromium
if [[ -x "$CHROMIUM" ]]; then
  echo "chromium: present ($CHROMIUM)"
  exit 0
fi
echo "chromium: missing ($CHROMIUM)"
if [[ "${1:-}" == "--check" ]]; then
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install your distribution's chromium so that $CHROMIUM exists" >&2
  exit 1
fi
if [[ "$(id -u)" != 0 ]]; then
  echo "run: sudo apt-get update && sudo apt-get install -y chromium" >&2
  exit 1
fi
echo "chromium: installing with apt-get"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium
echo "chromium: installed"
