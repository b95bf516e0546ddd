"""What decides, seeing only the device's readings (DESIGN.md). Imports no pybullet and no ``envs``.

* :mod:`policies.finger_model`: quasi-static minimum-energy finger model, reference profiles (eqs. 4-12);
* :mod:`policies.pip_inverse`: l_pip^-1 as a 5th-order polynomial (eq. 11);
* :mod:`policies.reference_tables`: the float32 tables the device looks up (free and MCP-locked references);
* :mod:`policies.state_machine`: per-finger grasp-state estimator and state machine, the firmware's golden model;
* :mod:`policies.coordinator`: the hand's contact-pause coordinator over five fingers.

Recognition and learned policies come with the hand-level issues.
"""
