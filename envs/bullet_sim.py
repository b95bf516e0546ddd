"""The one place that owns a PyBullet client: connection, time step, gravity, body loading, rendering.

Each env makes its own :class:`BulletSim` (DIRECT mode, or GUI for ``render_mode="human"``), so many envs
per process are safe. The physics runs at the device's 1 kHz loop with one solver sub-step.

**Copies and pickles.** A PyBullet client is a connection id into the C library's process-global table:
copying the Python object copies the id, so two "copies" would drive one physics world and deleting either
would disconnect both. A :class:`BulletSim` therefore refuses ``copy.copy``, ``copy.deepcopy`` and
``pickle`` with a ``TypeError`` saying how to make a second, independent env (:data:`COPY_MESSAGE`), and so
does every env (:class:`OwnsBulletSim`, before and after ``reset``).
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Any, Iterator, Sequence, Tuple

import numpy as np
import pybullet as pb
from pybullet_utils import bullet_client

_step_simulation = pb.stepSimulation  # bound once: BulletSim.step runs every 1 ms tick


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the C library's own prints (PyBullet writes ``argv[0]=`` on every connect), which would
    otherwise break progress bars; Python-level output is untouched."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (e.g. captured): nothing to silence
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


COPY_MESSAGE = ("a TendonHand env owns a PyBullet physics client, which cannot be copied or pickled (a copy would "
                "drive the same physics world, and deleting it would disconnect the original): make a second, "
                "independent env instead, with gym.make(env.spec.id, **env.spec.kwargs) or the env's constructor "
                "(in a fresh or spawned process use the module-prefixed id 'envs:TendonHand/...'), and reset it")


class OwnsBulletSim:
    """Mixin of the envs: ``copy.copy``, ``copy.deepcopy`` and ``pickle`` of the env raise ``TypeError``
    (:data:`COPY_MESSAGE`) whether or not it has been reset, so the rule does not depend on its state."""

    def __reduce_ex__(self, protocol: object) -> Any:
        raise TypeError(COPY_MESSAGE)

    def __deepcopy__(self, memo: dict) -> Any:
        raise TypeError(COPY_MESSAGE)

    def __copy__(self) -> Any:
        raise TypeError(COPY_MESSAGE)


class BulletSim(OwnsBulletSim):
    """A PyBullet world stepping at ``dt`` seconds: headless (DIRECT), or PyBullet's OpenGL window with
    ``gui=True`` (one per process, PyBullet's limit; the caller checks that a display exists)."""

    def __init__(self, dt: float = 1e-3, gravity: Sequence[float] = (0.0, 0.0, -9.81),
                 solver_iterations: int = 50, gui: bool = False) -> None:
        with _quiet_stdout():
            self.client = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self.dt = dt
        self.client.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=0,
                                              numSolverIterations=solver_iterations,
                                              deterministicOverlappingPairs=1)
        self.set_gravity(gravity)

    # copies and pickles refused by OwnsBulletSim (module docstring, "Copies and pickles")

    def set_gravity(self, gravity: Sequence[float]) -> None:
        self.gravity = tuple(float(g) for g in gravity)
        self.client.setGravity(*self.gravity)

    def load_urdf(self, path: Path | str, position: Sequence[float] = (0.0, 0.0, 0.0),
                  orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0), fixed: bool = True) -> int:
        return self.client.loadURDF(str(path), basePosition=list(position), baseOrientation=list(orientation),
                                    useFixedBase=fixed, flags=pb.URDF_USE_INERTIA_FROM_FILE)

    def joint_indices(self, body: int) -> dict[str, int]:
        """Joint name -> index of a body."""
        c = self.client
        return {c.getJointInfo(body, i)[1].decode(): i for i in range(c.getNumJoints(body))}

    def link_indices(self, body: int) -> dict[str, int]:
        """Link name -> index of a body (the base is -1)."""
        c = self.client
        out = {c.getBodyInfo(body)[0].decode(): -1}
        for i in range(c.getNumJoints(body)):
            out[c.getJointInfo(body, i)[12].decode()] = i
        return out

    def free_joints(self, body: int, joints: Sequence[int]) -> None:
        """Disable the default velocity motors so TORQUE_CONTROL acts alone (bullet3 #1562, #2135)."""
        self.client.setJointMotorControlArray(body, list(joints), pb.VELOCITY_CONTROL,
                                              forces=[0.0] * len(joints))
        for j in joints:
            self.client.changeDynamics(body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        self.client.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0)

    def step(self) -> None:
        """One physics tick of ``dt`` [s]: pybullet's function itself with the client's id (the client
        wrapper's ``__getattr__`` builds a partial at every call: ~2 us of each 1 kHz tick, issue 12 item 7)."""
        _step_simulation(physicsClientId=self.client._client)

    def render(self, target: Sequence[float], distance: float, yaw: float, pitch: float,
               up_axis: int = 2, width: int = 480, height: int = 360) -> np.ndarray:
        """RGB image (height, width, 3) uint8 from the headless TinyRenderer."""
        c = self.client
        view = c.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(target), distance=distance,
                                                   yaw=yaw, pitch=pitch, roll=0.0, upAxisIndex=up_axis)
        proj = c.computeProjectionMatrixFOV(fov=45.0, aspect=width / height, nearVal=0.01, farVal=2.0)
        _, _, rgba, _, _ = c.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        try:
            self.client.disconnect()
        except pb.error:
            pass


def joint_states(sim: BulletSim, body: int, joints: Sequence[int]) -> Tuple[list, list]:
    """Positions and velocities of ``joints`` in one ``getJointStates`` call."""
    states = sim.client.getJointStates(body, joints)
    return [s[0] for s in states], [s[1] for s in states]
