"""The tendon bank's compiled twin: ``tendon_bank.c`` (the per-tick plant math of :mod:`envs.tendon_bank`),
its cffi module ``_tendon_bank`` (built by setup.py from ``envs/_build_bank.py``) and :mod:`.cbank`, the
Python side that feeds it. Not part of the libc-free firmware core: it uses libm."""
