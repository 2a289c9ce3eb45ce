#!/usr/bin/env bash
# Install the system libraries vdanim's offscreen renderer needs, if any are missing.
#
#   scripts/install-system-deps.sh          install what is missing (as root), else say how
#   scripts/install-system-deps.sh --check  only report; exit 1 if something is missing
#
# OpenGL through EGL without a display: libEGL + Mesa's EGL vendor + Mesa's drivers (llvmpipe
# renders on the CPU where there is no GPU) + libGL. Idempotent: with everything present it
# only says so. Debian/Ubuntu (apt); elsewhere it checks the libraries with ldconfig and says
# what to install.
set -euo pipefail

PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libgl1)
LIBS=(libEGL.so.1 libGL.so.1)

check_only=0
if [[ "${1:-}" == "--check" ]]; then check_only=1; fi

have_lib() { ldconfig -p 2>/dev/null | grep -q "[[:space:]]$1 "; }

if ! command -v dpkg-query >/dev/null 2>&1; then
  missing_libs=()
  for lib in "${LIBS[@]}"; do have_lib "$lib" || missing_libs+=("$lib"); done
  if ((${#missing_libs[@]} == 0)); then
    echo "system deps: EGL and GL libraries present (${LIBS[*]})"
    exit 0
  fi
  echo "system deps: missing ${missing_libs[*]}; install your distribution's EGL + Mesa" \
       "packages (Debian/Ubuntu: ${PACKAGES[*]})" >&2
  exit 1
fi

missing=()
for pkg in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done

if ((${#missing[@]} == 0)); then
  echo "system deps: all present (${PACKAGES[*]})"
  exit 0
fi

echo "system deps: missing ${missing[*]}"
if ((check_only)); then
  exit 1
fi
if [[ "$(id -u)" != 0 ]]; then
  echo "run: sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
echo "system deps: installing ${missing[*]} with apt-get"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "system deps: installed ${missing[*]}"
