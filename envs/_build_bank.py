"""cffi (API mode) build of ``envs._bank._tendon_bank``: the tendon bank's compiled plant math
(``envs/_bank/tendon_bank.c``, the twin of :mod:`envs.tendon_bank`'s Python reference), registered in
setup.py's ``cffi_modules`` beside the firmware's binding. It links libm and is compiled without fused
multiply-adds or fast-math, so that every operation rounds as Python's does (bit-identical parity).
"""

import hashlib
from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent
BANK_DIR = HERE / "_bank"
SOURCES = ("tendon_bank.h", "tendon_bank.c")


def source_hash() -> str:
    """sha256 over the bank's C header and source: compiled into the extension, so that a build older
    than the sources is detectable (an editable install does not rebuild C on its own)."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (BANK_DIR / name).read_bytes())
    return h.hexdigest()


def _cdef() -> str:
    """The header's declarations as cffi reads them (no preprocessor lines)."""
    text = (BANK_DIR / "tendon_bank.h").read_text()
    body = text[text.index("typedef struct"):text.rindex("#endif")]
    return body.replace("TB_MAX_SWITCH + 1", "9").replace("TB_MAX_SWITCH", "8") + \
        "\n#define TB_MAX_SWITCH 8\nconst char *tb_source_hash(void);\n"


ffibuilder = FFI()
ffibuilder.cdef(_cdef())
ffibuilder.set_source(
    "envs._bank._tendon_bank",
    '#include "tendon_bank.h"\nconst char *tb_source_hash(void) { return "%s"; }\n' % source_hash(),
    sources=[str((BANK_DIR / "tendon_bank.c").relative_to(HERE.parent))],
    include_dirs=[str(BANK_DIR)],
    libraries=["m"],
    extra_compile_args=["-std=c99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off", "-fno-fast-math",
                        "-D_DEFAULT_SOURCE"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
