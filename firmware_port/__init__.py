"""C99 port of the on-device state machine, estimator and coordinator (firmware-port issue).

Held in tick-for-tick parity with ``policies``; tables are generated from ``policies``' model.
"""
