"""What decides, seeing only the device's readings (DESIGN.md): the quasi-static finger model and
reference profiles, the grasp-state estimator and per-finger state machine (the firmware's golden
model), the hand coordinator, recognition and learned policies. Imports no pybullet and no ``envs``.

The foundation issue delivers the hand description these build on (``hand_urdf``); the modules
themselves arrive with the quasi-static-model and estimator issues.
"""
