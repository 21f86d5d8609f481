#!/usr/bin/env bash
# A core-only install in a fresh venv (numpy, scipy, Gymnasium and nothing else): .ci/core_only.py checks
# that the core works and that each missing extra is named in one ImportError.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="$(mktemp -d)/core-only"
python -m venv "$venv"
"$venv/bin/python" -m pip install --quiet -e .
"$venv/bin/python" .ci/core_only.py
rm -rf "$venv"
