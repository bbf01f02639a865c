#!/usr/bin/env bash
# Refresh requirements.lock: resolve every dependency (serving, tests, benchmarks) at its
# newest version allowed by pyproject.toml in a scratch environment, and write the exact
# versions. Then run `bash scripts/test.sh` (which installs from the new lock) and commit the
# lock only when it is green.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
"$PY" -m venv "$scratch/venv"
pip=("$scratch/venv/bin/python" -m pip --quiet --disable-pip-version-check)
"${pip[@]}" install --upgrade pip setuptools
"${pip[@]}" install ".[test,bench]"
{
  echo "# CBF Lab's lock: the exact versions every install uses (pip constraints)."
  echo "# Written by scripts/lock.sh on $(date -u +%Y-%m-%d) with $("$PY" --version)."
  echo "# Refresh: bash scripts/lock.sh && bash scripts/test.sh; commit when green."
  "$scratch/venv/bin/python" -m pip freeze --all --disable-pip-version-check \
    | grep -v -i -E "^cbf-lab( |=|@)" | LC_ALL=C sort -f
} > requirements.lock.new
mv requirements.lock.new requirements.lock
echo "wrote requirements.lock ($(grep -vc '^#' requirements.lock) packages)"
