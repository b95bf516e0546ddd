"""C99 port of the on-device state machine, estimator and coordinator (firmware-port issue).

Held in tick-for-tick parity with ``policies``; tables are generated from ``policies``' model.
Sources: ``include/`` (psf_fw.h core API, psf_hal.h board HAL, generated psf_tables.h), ``src/`` (core),
``board/main.c`` (Teensy wiring, target build only), ``host/`` (trace driver for the sanitizer and
callgrind runs), ``Makefile`` (host / asan / target builds). ``firmware_port.fsm`` holds the Python
wrappers of the cffi extension ``firmware_port._psf`` that setup.py builds.
"""
