#!/usr/bin/env bash
# Make sure Node.js >= 18 and npm are there for the web tests (web/, `make test`).
#
#   scripts/install-node.sh          install Debian's nodejs + npm when missing (as root), else say how
#   scripts/install-node.sh --check  only report; exit 1 if something is missing
#
# Idempotent: with a recent enough node and npm on PATH it only says so.
set -euo pipefail

MIN_MAJOR=18
check_only=0
if [[ "${1:-}" == "--check" ]]; then check_only=1; fi

have() { command -v "$1" >/dev/null 2>&1; }
major() { node -p 'process.versions.node.split(".")[0]' 2>/dev/null || echo 0; }
ok() { have node && have npm && (( $(major) >= MIN_MAJOR )); }

if ok; then
  echo "node: $(node --version), npm $(npm --version)"
  exit 0
fi
if have node; then found="node $(node --version)"; else found="no node"; fi
have npm || found="$found, no npm"
echo "node: the web tests need Node.js >= $MIN_MAJOR and npm; found $found"
if ((check_only)); then
  exit 1
fi
if ! have apt-get || [[ "$(id -u)" != 0 ]]; then
  echo "install them: sudo apt-get install nodejs npm (Debian/Ubuntu), or Node.js >= $MIN_MAJOR" \
       "from your distribution" >&2
  exit 1
fi
echo "node: installing nodejs and npm with apt-get"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends nodejs npm
if ! ok; then
  echo "node: after apt-get, $(node --version 2>/dev/null || echo 'no node') is older than" \
       "$MIN_MAJOR; install Node.js >= $MIN_MAJOR by hand" >&2
  exit 1
fi
echo "node: installed $(node --version), npm $(npm --version)"
