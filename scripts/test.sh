#!/usr/bin/env bash
# Install (from the lock, when it changed) and run every test, browser and hosting tests
# included, plus ruff. Browser tests need Debian's chromium, hosting tests its nginx; as root we
# install them when they are missing. Arguments go to pytest, except:
#   --latest   test the newest versions pyproject.toml allows, without the lock (.venv-latest)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv setup=(--test) args=()
for arg in "$@"; do
  if [ "$arg" = --latest ]; then venv=.venv-latest setup=(--latest); else args+=("$arg"); fi
done
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v nginx >/dev/null 2>&1 || [ -x /usr/sbin/nginx ] || missing+=(nginx)
if [ "${#missing[@]}" -gt 0 ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian ${missing[*]} for the browser and hosting tests"
  bash scripts/apt-install.sh "${missing[@]}"
fi
bash scripts/setup.sh "${setup[@]}"
"$venv/bin/ruff" check .
mkdir -p artifacts
exec "$venv/bin/python" -m pytest -q ${args[@]+"${args[@]}"}
