#!/usr/bin/env bash
# Install (from the lock, when it changed) and start CBF Lab on http://127.0.0.1:8080.
# Extra args go to `cbf-lab serve`.
# With --workers N (a class), nginx is needed: as root it is installed when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh  # from the lock; only when it or pyproject.toml changed
case " $* " in
  *" --workers "*|*" --workers="*)
    if ! command -v nginx >/dev/null 2>&1 && [ ! -x /usr/sbin/nginx ] && [ "$(id -u)" = 0 ]; then
      bash scripts/apt-install.sh nginx
    fi ;;
esac
exec .venv/bin/cbf-lab serve "$@"
