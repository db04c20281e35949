#!/usr/bin/env bash
# Create .venv with Python >= 3.12 and install rcpo_jax into it: `scripts/setup.sh [EXTRAS]`,
# e.g. `scripts/setup.sh dev`. Python 3.12 because pip gives 3.11 at most jax 0.10.2, which
# deadlocks in batched linear algebra on small CPUs; python3 is used when new enough, else
# pyenv's 3.12 (what the tests ran on), else a newer pyenv Python, else python3.12 / 3.13.
set -euo pipefail
cd "$(dirname "$0")/.."
new_enough() { "$1" -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; }
PY=""
pyenv_root=${PYENV_ROOT:-$HOME/.pyenv}
for candidate in python3 \
    $(ls -d "$pyenv_root"/versions/3.12*/bin/python 2>/dev/null | sort -rV) \
    $(ls -d "$pyenv_root"/versions/3.1[3-9]*/bin/python 2>/dev/null | sort -V) \
    python3.12 python3.13; do
  if command -v "$candidate" >/dev/null 2>&1 && new_enough "$candidate"; then PY=$candidate; break; fi
done
if [ -z "$PY" ]; then
  echo "setup.sh: need Python >= 3.12 (python3 is $(python3 --version 2>&1)); install one (pyenv install 3.12)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ] || ! new_enough .venv/bin/python; then
  rm -rf .venv
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
extras=${1:-}
.venv/bin/python -m pip install -q -e ".${extras:+[$extras]}"
if [[ ",$extras," == *,dev,* ]]; then
  # The adapter tests' Playground and gymnax, without their pins: playground 0.2.0 requires
  # packages its adapter does not use, gymnax 1.1.0 jax < 0.12 (this venv has 0.12).
  .venv/bin/python -m pip install -q --no-deps playground==0.2.0 gymnax==1.1.0
fi
echo "setup.sh: .venv ready ($(.venv/bin/python --version), jax $(.venv/bin/python -c 'import jax; print(jax.__version__)'))"
