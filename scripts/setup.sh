#!/usr/bin/env bash
# Install CBF Lab into a virtual environment, from the lock. Idempotent and quick when nothing
# changed: it reinstalls only when pyproject.toml or requirements.lock changed (or when a
# larger set of extras is asked for than was installed).
#   bash scripts/setup.sh            # what serving needs, into .venv
#   bash scripts/setup.sh --test     # and the test tools
#   bash scripts/setup.sh --latest   # the test tools at their newest versions, without the
#                                    # lock, into .venv-latest (to see what a refresh would do)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
LOCK=requirements.lock
venv=.venv extras="" latest=""
for arg in "$@"; do
  case "$arg" in
    --test) extras="[test]" ;;
    --latest) venv=.venv-latest extras="[test]" latest=1 ;;
    *) echo "setup.sh: unknown option $arg (use --test or --latest)" >&2; exit 2 ;;
  esac
done
if [ ! -x "$venv/bin/python" ]; then
  "$PY" -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip --quiet --disable-pip-version-check)
if [ -n "$latest" ]; then
  "${pip[@]}" install --upgrade pip setuptools
  "${pip[@]}" install --upgrade --upgrade-strategy eager -e ".$extras"
  exit 0
fi
key="$(cat pyproject.toml "$LOCK" | sha256sum | cut -c1-16)"
stamp="$venv/.cbf-lab-installed"
if [ -f "$stamp" ] && grep -qxF "$key ${extras:-base}" "$stamp"; then
  exit 0  # this install already matches the lock
fi
if [ -z "$extras" ] && [ -f "$stamp" ] && grep -qxF "$key [test]" "$stamp"; then
  exit 0  # the test install holds everything serving needs
fi
echo "installing CBF Lab${extras:+ $extras} from $LOCK into $venv ..."
# PIP_CONSTRAINT reaches the isolated build environment too, so the build backend is locked.
export PIP_CONSTRAINT="$PWD/$LOCK"
log="$venv/.cbf-lab-install.log"
# The build backend's notes go to the log; they are shown only when the install fails.
if ! { "${pip[@]}" install pip setuptools && "${pip[@]}" install -e ".$extras"; } >"$log" 2>&1
then
  cat "$log" >&2
  echo "install failed (log: $log)" >&2
  exit 1
fi
"${pip[@]}" check
{ grep -vx "$key.*" "$stamp" 2>/dev/null || true; echo "$key ${extras:-base}"; } > "$stamp.new"
mv "$stamp.new" "$stamp"
