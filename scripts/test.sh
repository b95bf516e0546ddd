#!/usr/bin/env bash
# The whole test suite: set up ./.venv, then run pytest on two workers.
set -euo pipefail
source "$(dirname "$0")/_setup_venv.sh"
# firmware: the Cortex-M7 cross compiler and valgrind (instruction counts), installed when missing
command -v arm-none-eabi-gcc >/dev/null || (apt-get update && apt-get install -y gcc-arm-none-eabi)
command -v valgrind >/dev/null || (apt-get update && apt-get install -y valgrind)
make -s -C firmware_port target BUILD="$(mktemp -d)"
# the editable install rebuilds the C extensions only when setup.py changes: rebuild them when the C is newer
# (the firmware's binding and the tendon bank's compiled plant)
python -c "import sys, firmware_port.fsm as f, envs._bank.cbank as b
sys.exit(not (f.extension_is_current() and b.extension_is_current()))" 2>/dev/null \
    || python -m pip install --quiet --no-deps --no-build-isolation -e .
python -m pytest -q -n 2 tests "$@"
