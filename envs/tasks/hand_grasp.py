"""``TendonHand/HandGrasp-v0``'s task: the hand on the arm starts at a graspable pose beside a library
object standing on the table; grasp it, lift it 5 cm, hold it 2 s, without fracture and without dropping
it (issue 9 item 7; the paper's hand-level demonstrations, Section V, Figs. 11-12).

**Scene** (world frame, gravity -z): the arm's base at the origin, a table plane at z = 0, one object of
the library (:mod:`envs.object_library`) at ``(0.5, 0)`` m plus a placement jitter (uniform +-``jitter``
per axis), its yaw random for non-round objects. The hand starts at the *grasp pose* (:func:`grasp_pose`):

* ``sideways`` (objects at least 70 mm tall): palm vertical, palmar side facing the object, the fingers'
  joint axes vertical, so they wrap around a standing cylinder, cone or sphere; the middle finger's plane at
  mid-height (at least 45 mm above the table so that the little finger clears it);
* ``top`` (shorter objects): palm horizontal above the object, palmar side down, thumb side away from the arm.

The object's axis sits in front of the proximal phalanges (palm x from
:func:`hand_urdf.grasp_geometry.power_grasp_x`: 140 mm for a 50 mm object, 143.75 mm at 65 mm, 140 mm from
80 mm on, from the opposed thumb's search and the rule-based grasp over the blind-grasp set) and its surface
``approach_gap`` (8 mm) plus :func:`~hand_urdf.grasp_geometry.power_grasp_clearance` (0.075 mm per mm of width
beyond 50 mm, so that the descending hand clears wider objects) off the palmar surface.

**Reward** per step (ground truth, evaluation-side only):

* ``+0.1 * n_touching / 5``: digits (five PSF channels) touching the object with > 0.1 N;
* ``+1.0 * clip(lift / 0.05, 0, 1)`` while at least two digits touch (lift = rise of the object's centre);
* ``-0.01 * mean(duty^2)`` (effort);
* terminal: ``+10`` on success, ``-10`` on fracture, ``-5`` on a drop.

**Success**: the object's centre has stayed >= 45 mm above its start (5 cm lift with 5 mm tolerance for
slip) for 2 s continuously, no fracture; then the episode terminates with ``info["is_success"] = True``.
**Termination** also on fracture (``info["fracture"]``) and on a drop (the object lifted >= 20 mm and then
back below 10 mm, or the hand lost it). **Truncation**: ``max_seconds`` (12 s) by the registered step
limit.

**info** adds ``object`` (name), ``category``, ``material``, ``object_position`` (3,), ``lift`` [m],
``digits_touching`` (5,) bool, ``digit_forces`` (5,) N, ``fracture``, ``dropped``, ``is_success``,
``grasp_pose`` (``sideways``/``top``).
"""

from __future__ import annotations

import math
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import pybullet as pb

from hand_urdf.channels import PSF_CHANNELS
from hand_urdf.grasp_geometry import POWER_X, POWER_X_PER_DIAMETER, grasp_pose, power_grasp_x  # noqa: F401

from .. import object_library as lib

LIFT = 0.05  # m, commanded lift
LIFT_OK = 0.045  # m, counts as lifted (5 mm of slip allowed)
HOLD_S = 2.0  # s held after lifting
DROP_ARMED = 0.02  # m: lifted this far, a fall below DROP_BELOW is a drop
DROP_BELOW = 0.01
TOUCH_N = 0.1  # N: a digit touches
OBJECT_XY = (0.5, 0.0)
# m: a sideways episode starts this far straight above its grasp pose (the hand clears the 180 mm ketchup
# bottle's top); the grasp pose is reached by descending it (the rule-based host does, while the thumb
# opposes). Part of the task's definition, like a pre-grasp pose.
DESCENT = 0.15
SETS = lib.SETS
# links of each PSF channel's digit in hand.urdf (proximal first)
DIGIT_LINKS = {name: ((f"{name}_proximal", f"{name}_distal", f"{name}_pad") if name != "thumb_ip"
                      else ("thumb_metacarpal", "thumb_distal", "thumb_pad")) for name in PSF_CHANNELS}


class HandGraspTask:
    """The HandGrasp task (see module docstring). ``objects``: a set name (``blind_grasp``, ``irregular``,
    ``fragile``), ``"all"``, or a sequence of entry names; ``jitter`` [m] placement noise."""

    name = "HandGrasp"
    max_seconds = 12.0

    def __init__(self, objects: str | Sequence[str] = "blind_grasp", jitter: float = 0.005,
                 approach_gap: float = 0.008, object_xy: Sequence[float] = OBJECT_XY) -> None:
        library = lib.default_library()
        if isinstance(objects, str):
            if objects == "all":
                names = library.names()
            elif objects in SETS:
                names = library.names(objects)
            elif objects in library.names():
                names = [objects]
            else:
                raise ValueError(f"objects must be 'all', a set {list(SETS)}, an entry name or a list of entry "
                                 f"names, got {objects!r}")
        else:
            if not isinstance(objects, Iterable):
                raise TypeError(f"objects must be 'all', a set {list(SETS)}, an entry name or a list of entry "
                                f"names, got {objects!r}")
            names = list(objects)
            if not names:
                raise ValueError("objects must not be empty")
            for n in names:
                if not isinstance(n, str) or n not in library.names():
                    raise ValueError(f"unknown object {n!r}; the library has {library.names()}")
        if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or not (0.0 <= jitter <= 0.05):
            raise ValueError(f"jitter must be a number in [0, 0.05] m, got {jitter!r}")
        if isinstance(approach_gap, bool) or not isinstance(approach_gap, (int, float)) \
                or not (0.0 <= approach_gap <= 0.05):
            raise ValueError(f"approach_gap must be a number in [0, 0.05] m, got {approach_gap!r}")
        self.names: List[str] = names
        self.jitter = float(jitter)
        self.approach_gap = float(approach_gap)
        self.object_xy = (float(object_xy[0]), float(object_xy[1]))
        self.library = library
        self.obj: Optional[lib.LibraryObject] = None

    # ------------------------------------------------------------------ scene
    def build(self, env, rng: np.random.Generator) -> None:
        sim, arm, hand = env.sim, env.arm, env.hand
        self.env = env
        self.table = lib.table_plane(sim, library=self.library)
        name = self.names[int(rng.integers(len(self.names)))]
        entry = self.library[name]
        xy, yaw = self._placement(rng, entry)
        self.obj = lib.build(sim, name, xy, 0.0, yaw, touchers=(arm.body,), pad_stiffness=hand.params.pad.stiffness,
                             library=self.library)
        position, orn = self._arm_start(env)
        arm.ik_reset(position, orn)
        hand.reset()
        self.obj.reset()
        self._bookkeeping(env)

    def _placement(self, rng: np.random.Generator, entry: Dict[str, Any]) -> Tuple[Tuple[float, float], float]:
        """The object's (x, y) [m] and yaw [rad]: the task's spot plus the jitter, a random yaw if not round."""
        xy = (self.object_xy[0] + float(rng.uniform(-self.jitter, self.jitter)),
              self.object_xy[1] + float(rng.uniform(-self.jitter, self.jitter)))
        round_ = entry["shape"] in ("cylinder", "cone", "sphere")
        yaw = 0.0 if round_ else float(rng.uniform(-math.pi / 6, math.pi / 6))
        return xy, yaw

    def _arm_start(self, env) -> Tuple[np.ndarray, Tuple[float, float, float, float]]:
        """The TCP's start position (3,) [m] and orientation (xyzw): above (sideways) or at (top) the grasp pose."""
        arm, c = env.arm, env.sim.client
        lo, hi = self._aabb()
        centre = (lo + hi) / 2.0
        palm = env.hand.params.palm
        size = hi - lo
        pos, orn, kind = grasp_pose(centre, size, power_grasp_x(size), palm.thickness / 2.0, self.approach_gap)
        self.grasp_kind = kind
        rot = np.asarray(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
        self.grasp_tcp = pos + rot @ arm.tcp_offset  # the TCP at the grasp pose (ground truth)
        # sideways: the episode starts DESCENT above the grasp pose, so that the thumb opposes in free space
        # and the open ring of palm, fingers and thumb slides down over the object (the thumb's swing would
        # pass through an upright object placed in front of the palm)
        lift = DESCENT if kind == "sideways" else 0.0
        return self.grasp_tcp + np.array([0.0, 0.0, lift]), orn

    def _bookkeeping(self, env) -> None:
        c, arm = env.sim.client, env.arm
        self.start = np.asarray(c.getBasePositionAndOrientation(self.obj.body)[0], dtype=float)
        self._links = [[arm.links[l] for l in DIGIT_LINKS[n]] for n in PSF_CHANNELS]
        # hot path (every tick / step): link -> digit, and the client's calls bound once (BulletClient builds a
        # wrapper per attribute lookup)
        self._digit_of = {link: i for i, links in enumerate(self._links) for link in links}
        self._base_pose = c.getBasePositionAndOrientation
        self._contact_points = c.getContactPoints
        self.lift = 0.0
        self.max_lift = 0.0
        self.held_ticks = 0
        self.dropped = False
        self.success = False
        self._forces = np.zeros(len(PSF_CHANNELS))
        self._push = None

    def _aabb(self) -> Tuple[np.ndarray, np.ndarray]:
        c = self.env.sim.client
        body = self.obj.body
        boxes = [c.getAABB(body, l) for l in range(-1, c.getNumJoints(body))]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        return lo, hi

    def push_object(self, force: Sequence[float], ticks: int, offset: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Push the object with ``force`` (3,) [N, world] at its centre of mass + ``offset`` (3,) [m, world]
        for the next ``ticks`` ticks (disturbance studies, e.g. a hammer's impulse)."""
        f = np.asarray(force, dtype=float)
        o = np.asarray(offset, dtype=float)
        if f.shape != (3,) or o.shape != (3,) or not (np.all(np.isfinite(f)) and np.all(np.isfinite(o))):
            raise ValueError(f"force and offset must be finite (3,) vectors, got {force!r}, {offset!r}")
        if isinstance(ticks, bool) or not isinstance(ticks, (int, np.integer)) or ticks < 1:
            raise ValueError(f"ticks must be a positive int, got {ticks!r}")
        self._push = (f.tolist(), o, int(ticks))

    def before_tick(self) -> None:
        self.obj.actuate()
        if self._push is not None:
            f, o, n = self._push
            c = self.env.sim.client
            pos = np.asarray(c.getBasePositionAndOrientation(self.obj.body)[0])
            c.applyExternalForce(self.obj.body, -1, f, (pos + o).tolist(), pb.WORLD_FRAME)
            self._push = (f, o, n - 1) if n > 1 else None

    def after_tick(self) -> None:
        obj = self.obj
        obj.sense()
        z = self._base_pose(obj.body)[0][2]
        self.lift = z - self.start[2]
        self.max_lift = max(self.max_lift, self.lift)
        if self.lift >= LIFT_OK:
            self.held_ticks += 1
        else:
            self.held_ticks = 0
        if self.max_lift >= DROP_ARMED and self.lift < DROP_BELOW:
            self.dropped = True

    def digit_forces(self) -> np.ndarray:
        """Normal contact force [N] between each PSF digit and the object (ground truth)."""
        obj, body = self.obj, self.env.arm.body
        out = np.zeros(len(PSF_CHANNELS))
        if obj.contact is not None:
            for i, links in enumerate(self._links):
                out[i] = obj.contact.normal_forces(body, links)
        else:
            digit_of = self._digit_of
            for cp in self._contact_points(bodyA=body, bodyB=obj.body):
                i = digit_of.get(cp[3])
                if i is not None:
                    out[i] += cp[9]
        return out

    def divergence(self) -> Optional[str]:
        """Why the object's state left the reals this step, or None (the core env truncates on it)."""
        pos, orn = self._base_pose(self.obj.body)
        if not (all(math.isfinite(v) for v in pos) and all(math.isfinite(v) for v in orn)):
            return f"simulation diverged at tick {self.env.tick}: non-finite object pose"
        return None  # non-finite contact forces show in the reward, which the core env checks too

    def evaluate(self, env, action: np.ndarray) -> Tuple[float, bool, Dict[str, Any]]:
        forces = self.digit_forces()
        self._forces = forces
        touching = forces > TOUCH_N
        n = int(touching.sum())
        reward = 0.1 * n / len(PSF_CHANNELS)
        if n >= 2:
            reward += 1.0 * min(max(self.lift / LIFT, 0.0), 1.0)
        duties = np.asarray(action[: len(PSF_CHANNELS)], dtype=float)
        reward -= 0.01 * float(np.mean(duties ** 2))
        fracture = self.obj.fractured
        if self.max_lift >= DROP_ARMED and n == 0 and self.lift < LIFT_OK:
            self.dropped = True
        self.success = (not fracture) and self.held_ticks * env.sim.dt >= HOLD_S
        terminated = fracture or self.dropped or self.success
        if self.success:
            reward += 10.0
        elif fracture:
            reward -= 10.0
        elif self.dropped:
            reward -= 5.0
        return reward, terminated, {}

    def info(self) -> Dict[str, Any]:
        obj = self.obj
        pos = self._base_pose(obj.body)[0]
        out = {"object": obj.name, "category": obj.entry["category"], "material": obj.entry["material"],
               "object_position": np.asarray(pos), "lift": self.lift, "digits_touching": self._forces > TOUCH_N,
               "digit_forces": self._forces.copy(), "dropped": self.dropped, "is_success": self.success,
               "grasp_pose": self.grasp_kind}
        out.update({"fracture": obj.fractured, "peak_contact_force": obj.info()["peak_contact_force"],
                    "object_deformation": obj.deformation})
        return out
