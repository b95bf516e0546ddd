#!/usr/bin/env bash
# The whole test suite: set up ./.venv, then run pytest on two workers.
set -euo pipefail
source "$(dirname "$0")/_setup_venv.sh"
# firmware: the Cortex-M7 cross compiler, valgrind (instruction counts), clang (the second compiler's libc-free
# gate and libFuzzer) and QEMU (the Cortex-M7 core on the mps2-an500 board), installed when missing
missing=""
command -v arm-none-eabi-gcc >/dev/null || missing="$missing gcc-arm-none-eabi"
command -v valgrind >/dev/null || missing="$missing valgrind"
command -v clang >/dev/null || missing="$missing clang"
command -v qemu-system-arm >/dev/null || missing="$missing qemu-system-arm"
if [ -n "$missing" ]; then apt-get update && apt-get install -y --no-install-recommends $missing; fi
# libFuzzer's runtime is only a Recommends of clang's Debian packages: install it when a fuzzer does not link
probe="$(mktemp -d)"
echo 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }' \
    > "$probe/f.c"
clang -fsanitize=fuzzer "$probe/f.c" -o "$probe/f" 2>/dev/null || {
    v="$(clang -dumpversion | cut -d. -f1)"; apt-get update && apt-get install -y --no-install-recommends "libclang-rt-$v-dev"; }
rm -rf "$probe"
make -s -C firmware_port target BUILD="$(mktemp -d)"
# the optional Ray extra (tests/test_backend.py's Ray test), installed when missing or not at setup.py's pin
python - <<'EOF' 2>/dev/null || python -m pip install --quiet --no-build-isolation -e ".[ray]"
import importlib.metadata as m
for req in m.requires("tendonhand-sim") or []:
    pin, _, marker = req.partition(";")
    if "extra" in marker and "ray" in marker:
        name, _, version = pin.strip().partition("==")
        assert m.version(name) == version, req
EOF
# the editable install rebuilds the C extensions only when setup.py changes: rebuild them when the C is newer
# (the firmware's binding and the tendon bank's compiled plant)
python -c "import sys, firmware_port.fsm as f, envs._bank.cbank as b
sys.exit(not (f.extension_is_current() and b.extension_is_current()))" 2>/dev/null \
    || python -m pip install --quiet --no-deps --no-build-isolation -e .
python -m pytest -q -n 2 tests "$@"
