#!/usr/bin/env bash
# Install esm_lit with its dev extras and run the default (non-slow) test suite.
# torch is pinned here (a CPU wheel on machines that ship one locally; the CUDA build from PyPI elsewhere).
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install -q "torch==${ESM_LIT_TORCH:-2.13.0}" -e ".[dev]"
python -m pytest -m "not slow" -q "$@"
