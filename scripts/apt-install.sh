#!/usr/bin/env bash
# Install Debian packages as root without starting their services: CBF Lab runs chromium and
# nginx itself (nginx unprivileged, from a folder of its own), and Debian's nginx package would
# otherwise start a system nginx on port 80 of every interface.
#   bash scripts/apt-install.sh chromium nginx
set -euo pipefail
[ "$#" -gt 0 ] || exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
  echo "as root on Debian/Ubuntu: apt-get install -y $*" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
policy=/usr/sbin/policy-rc.d
ours=""
if [ ! -e "$policy" ]; then
  printf '#!/bin/sh\nexit 101\n' > "$policy" && chmod +x "$policy" && ours=1
fi
trap 'if [ -n "$ours" ]; then rm -f "$policy"; fi' EXIT
apt-get update -qq
apt-get install -y -qq "$@" >/dev/null
if printf '%s\n' "$@" | grep -qx nginx && command -v systemctl >/dev/null; then
  systemctl disable --now nginx >/dev/null 2>&1 || true  # not at boot either
fi
