"""Distribution ``tendonhand-sim``: simulation of the tendon-proprioceptive underactuated hand."""

from pathlib import Path

from setuptools import setup

HERE = Path(__file__).resolve().parent
REQUIREMENTS = [line.strip() for line in (HERE / "requirements.txt").read_text().splitlines()
                if line.strip() and not line.startswith(("#", "setuptools"))]

setup(
    name="tendonhand-sim",
    version="0.1.0",
    description="PyBullet + Gymnasium simulation of an underactuated hand with tendon-based proprioception",
    python_requires=">=3.11",
    packages=["hand_urdf", "envs", "policies", "firmware_port", "firmware_port.board", "experiments"],
    # data the code reads at run time: the URDFs, the object library and measured tables, the shipped models
    package_data={"hand_urdf": ["urdf/*.urdf"], "experiments": ["paper_figures.json"], "envs": ["*.json"],
                  "policies": ["models/*/*"]},
    install_requires=REQUIREMENTS,
    # optional: trials as Ray tasks (experiments._backend, --backend ray); the one pin of the extra (the
    # core's pins are requirements.txt); scripts/test.sh installs it for the Ray test
    extras_require={"ray": ["ray==2.40.0"]},
    # firmware_port: the C core as a static library built with the firmware's strict flags (float32
    # rounding as numpy: -ffp-contract=off, no fast-math), wrapped by cffi's API-mode glue (_build_ffi.py)
    libraries=[("psfcore", {"sources": ["firmware_port/src/psf_finger.c", "firmware_port/src/psf_hand.c",
                                        "firmware_port/src/psf_tables.c"],
                            "include_dirs": ["firmware_port/include"],
                            "cflags": ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion",
                                       "-Wconversion", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno"]})],
    # envs._bank._tendon_bank: the tendon bank's compiled plant math (libm; not part of the firmware core)
    cffi_modules=["firmware_port/_build_ffi.py:ffibuilder", "envs/_build_bank.py:ffibuilder"],
)
