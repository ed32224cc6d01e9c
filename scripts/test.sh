#!/usr/bin/env bash
# Build a fresh virtual environment (no system site packages), install esm_lit into it from pyproject.toml
# alone, and run the default (non-slow) test suite inside it. A package installed by hand anywhere else cannot
# hide a missing declaration: the environment is removed and made anew on every run (pip's download cache is
# reused). torch is pinned here: a CPU wheel on machines that ship one locally, PyPI's default build elsewhere.
#   ESM_LIT_TORCH=<version>   another torch
#   ESM_LIT_TEST_VENV=<dir>   where the environment goes (default .venv-test)
#   ESM_LIT_NO_BROWSER=1      do not try to install headless Chromium for the report's browser test
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -m slow` or `bash scripts/test.sh tests/run`.
# The report's browser test needs `chromium-headless-shell` (or `chromium`) on PATH: where it is missing and apt can
# install it (root, Debian/Ubuntu), it is installed; elsewhere the test skips and says why.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${ESM_LIT_TEST_VENV:-.venv-test}"
python="${PYTHON:-python3}"
rm -rf "$venv"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "torch==${ESM_LIT_TORCH:-2.13.0}" -e ".[dev]"
"$venv/bin/python" -m pip check
if [ -z "${ESM_LIT_NO_BROWSER:-}" ] && ! command -v chromium-headless-shell >/dev/null && ! command -v chromium >/dev/null \
    && command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
  timeout 300 apt-get install -y -qq chromium-headless-shell >/dev/null 2>&1 \
    || echo "scripts/test.sh: could not install chromium-headless-shell; the browser test will skip" >&2
fi
export PATH="$PWD/$venv/bin:$PATH"   # `esm-lit` in subprocess tests is this environment's
"$venv/bin/python" -m pytest -m "not slow" -q "$@"
