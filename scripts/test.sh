#!/usr/bin/env bash
# Install (first time) and run every test, browser and hosting tests included, plus ruff.
# Browser tests need Debian's chromium, hosting tests its nginx; as root we install them when
# they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v nginx >/dev/null 2>&1 || [ -x /usr/sbin/nginx ] || missing+=(nginx)
if [ "${#missing[@]}" -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian ${missing[*]} for the browser and hosting tests"
  bash scripts/apt-install.sh "${missing[@]}"
fi
bash scripts/setup.sh
.venv/bin/ruff check .
mkdir -p artifacts
exec .venv/bin/python -m pytest -q "$@"
