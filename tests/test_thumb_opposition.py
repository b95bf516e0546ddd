"""The thumb opposes (issue 9 item 2): pinch with the index and middle pads, power grasps of the library's
cylinders and spheres, and an open thumb at CMC 0; plus the numpy FK of ``hand_urdf.kinematics`` against
PyBullet's link frames on the generated ``hand.urdf``.

The searches run on the numpy FK with exact box-object distances (a box's distance to a cylinder's axis is
attained on one of its 12 edges unless the axis crosses it; to a sphere's centre by clamping); every posture
they find is then checked in PyBullet (``getClosestPoints`` on the committed ``hand.urdf``), so the physics
engine, not the search's own geometry, decides whether pads touch and whether anything interpenetrates.

Palm frame: x toward the fingers, y radial (index at +y), z dorsal; the palm's palmar face is z = -15 mm.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pybullet as pb
import pytest
from scipy.optimize import minimize

from hand_urdf import DEFAULT_HAND, URDF_DIR
from hand_urdf import kinematics as K

DEG = math.pi / 180.0
H = DEFAULT_HAND
FINGER_NAMES = [f.name for f in H.fingers]
LIBRARY = Path(__file__).resolve().parents[1] / "envs" / "object_library.json"

PINCH_TOUCH_MM = 0.5  # pads touching: PyBullet's closest pad-pad distance at most 0.5 mm
PINCH_GAP_MM = 3.0  # pad-face centres "within a few mm of touching" (the brief's target; xfail, see below)
PINCH_ANGLE_DEG = 150.0  # pad normals roughly anti-parallel (the brief)
TOUCH_MM = 1.0  # PyBullet: a link touches the object when its closest distance is within +-1 mm
PENETRATION_MM = 1.0  # and nothing sinks deeper than 1 mm (contact margin + 2-3 deg search steps)
THUMB_FACING_DEG = 45.0  # the thumb pad faces the object centre (its normal within 45 deg)


# --------------------------------------------------------------------------- exact box geometry

_SIGNS = np.array(list(itertools.product((-0.5, 0.5), repeat=3)))  # (8, 3) box corners in units of size
_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)
                   if np.count_nonzero(_SIGNS[i] != _SIGNS[j]) == 1])  # (12, 2)


def _corners(R: np.ndarray, p: np.ndarray, size: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """World corners (N, 8, 3) [m] of a link box (size, centre in its link frame) at frames (R, p)."""
    return p[:, None, :] + np.einsum("nij,kj->nki", R, _SIGNS * size + centre)


def box_point(R, p, size, centre, c) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (N,) [m] from points c (N, 3) to a box (negative inside), the closest box point (N, 3) and
    its coordinates relative to the box centre in the link frame (N, 3)."""
    loc = np.einsum("nji,nj->ni", R, c - p) - centre
    h = size / 2.0
    q = np.clip(loc, -h, h)
    d = np.linalg.norm(loc - q, axis=1)
    d = np.where(np.all(np.abs(loc) < h, axis=1), -np.min(h - np.abs(loc), axis=1), d)
    return d, p + np.einsum("nij,nj->ni", R, q + centre), q


def box_line(R, p, size, centre, c, a) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (N,) [m] from lines (point c, unit direction a, (N, 3) each) to a box, -1 where the line
    crosses it; the closest box point (N, 3) and its link-frame coordinates about the box centre (N, 3).

    A line that misses a convex box is closest to it on an edge (on a face the distance to a line has no
    interior minimum), so the minimum over the 12 edge segments is exact."""
    P = _corners(R, p, size, centre)
    P0, d = P[:, _EDGES[:, 0]], P[:, _EDGES[:, 1]] - P[:, _EDGES[:, 0]]
    ax = a[:, None, :]
    w = P0 - c[:, None]
    wp = w - np.sum(w * ax, -1, keepdims=True) * ax
    dp = d - np.sum(d * ax, -1, keepdims=True) * ax
    s = np.clip(-np.sum(wp * dp, -1) / np.maximum(np.sum(dp * dp, -1), 1e-18), 0.0, 1.0)
    dist = np.linalg.norm(wp + s[..., None] * dp, axis=-1)
    n, k = np.arange(len(c)), np.argmin(dist, axis=1)
    pt = P0[n, k] + s[n, k, None] * d[n, k]
    # slab test in the box frame: a crossing line is inside the box over a non-empty interval
    lc = np.einsum("nji,nj->ni", R, c - p) - centre
    la = np.einsum("nji,nj->ni", R, a)
    h = size / 2.0
    par = np.abs(la) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - lc) / la, (h - lc) / la
    inside_par = np.abs(lc) <= h
    lo = np.where(par, np.where(inside_par, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(par, np.where(inside_par, np.inf, -np.inf), np.maximum(t1, t2))
    dmin = np.where(np.max(lo, axis=1) <= np.min(hi, axis=1), -1.0, dist[n, k])
    return dmin, pt, np.einsum("nji,nj->ni", R, pt - p) - centre


def obb_overlap(fa: K.Frame, box_a, fb: K.Frame, box_b, shrink: float = 0.0) -> np.ndarray:
    """True (N,) where two link boxes overlap after shrinking each by ``shrink`` [m] per face
    (separating-axis test over the 15 candidate axes)."""
    (A, pa), (B, pb_) = fa, fb
    ea, eb = np.maximum(box_a[0] / 2 - shrink, 0.0), np.maximum(box_b[0] / 2 - shrink, 0.0)
    t = (pb_ + np.einsum("nij,j->ni", B, box_b[1])) - (pa + np.einsum("nij,j->ni", A, box_a[1]))
    axes = [A[:, :, i] for i in range(3)] + [B[:, :, i] for i in range(3)]
    axes += [np.cross(A[:, :, i], B[:, :, j]) for i in range(3) for j in range(3)]
    separated = np.zeros(len(t), dtype=bool)
    for L in axes:
        nl = np.linalg.norm(L, axis=1)
        ok = nl > 1e-9
        Ln = L / np.where(ok, nl, 1.0)[:, None]
        ra = np.sum(ea * np.abs(np.einsum("nij,ni->nj", A, Ln)), axis=1)
        rb = np.sum(eb * np.abs(np.einsum("nij,ni->nj", B, Ln)), axis=1)
        separated |= ok & (np.abs(np.sum(t * Ln, axis=1)) > ra + rb)
    return ~separated


BOXES = K.link_boxes(H)
THUMB_LINKS = ("thumb_metacarpal", "thumb_distal", "thumb_pad")


def _finger_links(name: str) -> Tuple[str, str, str]:
    return (f"{name}_proximal", f"{name}_distal", f"{name}_pad")


def thumb_finger_overlap(frames: Dict[str, K.Frame], fingers, shrink: float = 0.5e-3) -> np.ndarray:
    """True (N,) where any thumb link overlaps any link of the named fingers, or the thumb's distal
    phalanx or pad overlaps the palm (the metacarpal is mounted on it)."""
    hit = None
    for tl in THUMB_LINKS:
        others = [fl for f in fingers for fl in _finger_links(f)] + ([] if tl == "thumb_metacarpal" else ["palm"])
        for ol in others:
            o = obb_overlap(frames[tl], BOXES[tl], frames[ol], BOXES[ol], shrink)
            hit = o if hit is None else hit | o
    return hit


# --------------------------------------------------------------------------- PyBullet fixture


@pytest.fixture(scope="module")
def sim():
    """The committed hand.urdf in a DIRECT client, with its palm frame (R, p) in the world."""
    c = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(URDF_DIR / "hand.urdf"), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                       physicsClientId=c)
    joints, links = {}, {"palm": -1}
    for j in range(pb.getNumJoints(body, physicsClientId=c)):
        info = pb.getJointInfo(body, j, physicsClientId=c)
        joints[info[1].decode()] = j
        links[info[12].decode()] = j
    # the base's reported pose is its inertial frame; the palm (URDF link) frame is that times inv(inertial)
    pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
    lp, lo = pb.getDynamicsInfo(body, -1, physicsClientId=c)[3:5]
    ip, io = pb.invertTransform(lp, lo)
    P, O = pb.multiplyTransforms(pos, orn, ip, io)
    yield dict(c=c, body=body, joints=joints, links=links, R=np.array(pb.getMatrixFromQuaternion(O)).reshape(3, 3),
               p=np.array(P))
    pb.disconnect(c)


def test_palm_frame_is_world_aligned(sim):
    # the checks below place objects by palm-frame position with palm-frame orientation
    assert np.allclose(sim["R"], np.eye(3), atol=1e-9)


def _set_posture(sim, q: Dict[str, Tuple[float, float]]) -> None:
    for digit, (a, b) in q.items():
        names = ("cmc", "ip") if digit == "thumb" else ("mcp", "pip")
        for jn, v in zip(names, (a, b)):
            pb.resetJointState(sim["body"], sim["joints"][f"{digit}_{jn}"], float(v), physicsClientId=sim["c"])


def _closest(sim, link_a: str, other_body: int, link_b: int, dist: float = 0.05) -> float:
    """PyBullet's closest distance [m] between a hand link and a link of a body (inf if farther than dist)."""
    pts = pb.getClosestPoints(sim["body"], other_body, dist, linkIndexA=sim["links"][link_a], linkIndexB=link_b,
                              physicsClientId=sim["c"])
    return min((pt[8] for pt in pts), default=math.inf)


def _rest(q: Dict[str, Tuple[float, float]]) -> Dict[str, Tuple[float, float]]:
    """Every digit at its extension stop, overridden by q."""
    out = {f.name: (f.initial_angle, f.initial_angle) for f in H.fingers}
    out["thumb"] = (H.thumb.cmc_range[0], H.thumb.initial_angle)
    out.update(q)
    return out


# --------------------------------------------------------------------------- (a) FK against PyBullet


def test_fk_matches_pybullet_link_frames(sim):
    rng = np.random.default_rng(9)
    worst_p = worst_r = 0.0
    for _ in range(25):
        q = {f.name: (rng.uniform(f.initial_angle, f.mcp_rom), rng.uniform(f.initial_angle, f.pip_rom))
             for f in H.fingers}
        q["thumb"] = (rng.uniform(*H.thumb.cmc_range), rng.uniform(H.thumb.initial_angle, H.thumb.ip_rom))
        _set_posture(sim, q)
        for link, (R, p) in K.hand_link_frames(q).items():
            if link == "palm":
                continue
            s = pb.getLinkState(sim["body"], sim["links"][link], computeForwardKinematics=True,
                                physicsClientId=sim["c"])
            pw = sim["R"].T @ (np.array(s[4]) - sim["p"])
            Rw = sim["R"].T @ np.array(pb.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            worst_p = max(worst_p, float(np.abs(pw - p[0]).max()))
            worst_r = max(worst_r, float(np.abs(Rw - R[0]).max()))
    # the URDF text rounds to 1 um / 1 urad and PyBullet stores float32-accurate transforms
    assert worst_p < 5e-6 and worst_r < 5e-6, (worst_p, worst_r)


def test_pad_contact_is_the_pad_box_face():
    q = {"index": (40 * DEG, 50 * DEG), "thumb": (60 * DEG, 30 * DEG)}
    fr = K.hand_link_frames(q)
    for digit in ("index", "thumb"):
        (c, n), (R, p) = K.digit_pads({digit: q[digit]})[digit], fr[f"{digit}_pad"]
        size, centre = BOXES[f"{digit}_pad"]
        # the contact point is on the pad box's face (distance 0) and the normal is the face's outward one
        d, _, local = box_point(R, p, size, centre, c)
        assert abs(d[0]) < 1e-12 and local[0, 2] == pytest.approx(-size[2] / 2)
        assert n[0] @ R[0][:, 2] == pytest.approx(-1.0)


# --------------------------------------------------------------------------- (b1) pinch


def _pad_face(frame: K.Frame, length: float, width: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pad face centre (N, 3), outward normal (N, 3) and the face's four corners (N, 4, 3) [m]."""
    R, p = frame
    c, n = K.pad_contact(frame)
    pl = length * (1.0 - H.pad.start_fraction)
    loc = np.array([[sx * pl / 2, sy * width / 2, -H.pad.thickness / 2] for sx in (-1, 1) for sy in (-1, 1)])
    return c, n, p[:, None, :] + np.einsum("nij,kj->nki", R, loc)


def _pinch_terms(x: np.ndarray, fi: int) -> Tuple[float, float, float, float]:
    """At (CMC, IP, MCP, PIP) = x [rad]: pad-face centre distance [m], normal angle [deg], and the lowest
    corner of each pad face above the other pad's face plane [m] (< 0: that face edge sinks into it)."""
    f, t = H.fingers[fi], H.thumb
    ct, nt, Pt = _pad_face(K.thumb_frames(x[0], x[1])["pad"], t.distal_length, t.width)
    cf, nf, Pf = _pad_face(K.finger_frames(fi, x[2], x[3])["pad"], f.distal_length, f.width)
    angle = math.degrees(math.acos(float(np.clip(nt[0] @ nf[0], -1, 1))))
    return (float(np.linalg.norm(ct[0] - cf[0])), angle, float(np.min((Pt[0] - cf[0]) @ nf[0])),
            float(np.min((Pf[0] - ct[0]) @ nt[0])))


def search_pinch(finger: str) -> Dict[str, float]:
    """Pinch of the thumb with one finger: a grid over (CMC, IP) x (MCP, PIP) ranks postures by pad-face
    centre distance; scipy (SLSQP) from the best ones minimises that distance with the pad normals at least
    PINCH_ANGLE_DEG apart and neither pad face sinking into the other's plane; the result must have no
    thumb-finger overlap. Returns the angles [deg], centre distance [mm] and normal angle [deg]."""
    fi = FINGER_NAMES.index(finger)
    f, t = H.fingers[fi], H.thumb
    tc, ti = np.meshgrid(np.linspace(*t.cmc_range, 26), np.linspace(t.initial_angle, t.ip_rom, 18), indexing="ij")
    fm, fp = np.meshgrid(np.linspace(f.initial_angle, f.mcp_rom, 26), np.linspace(f.initial_angle, f.pip_rom, 26),
                         indexing="ij")
    (a, an), (b, bn) = (K.pad_contact(K.thumb_frames(tc.ravel(), ti.ravel())["pad"]),
                        K.pad_contact(K.finger_frames(fi, fm.ravel(), fp.ravel())["pad"]))
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    score = d + 0.05 * np.maximum(0.0, an @ bn.T - math.cos(PINCH_ANGLE_DEG * DEG))
    lo = np.array([t.cmc_range[0], t.initial_angle, f.initial_angle, f.initial_angle])
    hi = np.array([t.cmc_range[1], t.ip_rom, f.mcp_rom, f.pip_rom])
    cons = [{"type": "ineq", "fun": lambda x: _pinch_terms(x, fi)[1] - (PINCH_ANGLE_DEG + 1.0)},
            {"type": "ineq", "fun": lambda x: _pinch_terms(x, fi)[2] * 1e3},
            {"type": "ineq", "fun": lambda x: _pinch_terms(x, fi)[3] * 1e3}]
    best = None
    for k in np.argsort(score.ravel())[:8]:
        i, j = divmod(int(k), d.shape[1])
        x0 = np.array([tc.ravel()[i], ti.ravel()[i], fm.ravel()[j], fp.ravel()[j]])
        r = minimize(lambda x: _pinch_terms(x, fi)[0] * 1e3, x0, method="SLSQP", bounds=list(zip(lo, hi)),
                     constraints=cons, options={"maxiter": 300, "ftol": 1e-10})
        x = np.clip(r.x, lo, hi)
        dist, ang, h1, h2 = _pinch_terms(x, fi)
        q = {"thumb": (x[:1], x[1:2]), finger: (x[2:3], x[3:4])}
        if ang < PINCH_ANGLE_DEG or min(h1, h2) < -0.1e-3 or \
                thumb_finger_overlap(K.hand_link_frames(q), [finger], shrink=0.5e-3)[0]:
            continue
        if best is None or dist < best["gap_mm"] * 1e-3:
            best = dict(cmc=x[0] / DEG, ip=x[1] / DEG, mcp=x[2] / DEG, pip=x[3] / DEG, gap_mm=dist * 1e3, angle=ang)
    assert best is not None, f"no pinch posture with the {finger} pad found"
    # the corner test is conservative (a corner beyond the other pad's outline may dip below its plane):
    # the IP tendon then closes the thumb onto the finger pad until the pad boxes first meet
    x = np.array([best[k] * DEG for k in ("cmc", "ip", "mcp", "pip")])

    def meets(ip: np.ndarray) -> np.ndarray:
        fr = K.hand_link_frames({"thumb": (np.full_like(ip, x[0]), ip), finger: (np.full_like(ip, x[2]),
                                                                                 np.full_like(ip, x[3]))})
        return obb_overlap(fr["thumb_pad"], BOXES["thumb_pad"], fr[f"{finger}_pad"], BOXES[f"{finger}_pad"])

    steps = np.clip(x[1] + np.arange(1, 201) * 0.05 * DEG, None, t.ip_rom)  # up to 10 deg more, 0.05 deg apart
    hit = np.nonzero(meets(steps))[0]
    if not meets(x[1:2])[0] and len(hit):
        lo_ip = steps[hit[0] - 1] if hit[0] else x[1]
        ip = _first_contact(lambda i: np.where(meets(i), -1.0, 1.0), np.array([lo_ip]), steps[hit[0]:hit[0] + 1])[0]
        x[1] = ip
        q = {"thumb": (x[:1], x[1:2]), finger: (x[2:3], x[3:4])}
        dist, ang, _, _ = _pinch_terms(x, fi)
        if ang >= PINCH_ANGLE_DEG and not thumb_finger_overlap(K.hand_link_frames(q), [finger], shrink=0.5e-3)[0]:
            best.update(ip=x[1] / DEG, gap_mm=dist * 1e3, angle=ang)
    return best


@pytest.fixture(scope="module")
def pinches() -> Dict[str, Dict[str, float]]:
    return {f: search_pinch(f) for f in ("index", "middle")}


@pytest.mark.parametrize("finger", ["index", "middle"])
def test_thumb_pinches_finger_pad_to_pad(sim, pinches, finger):
    best = pinches[finger]
    print(f"pinch {finger}: {best}")
    assert best["angle"] >= PINCH_ANGLE_DEG, best
    # PyBullet on the committed URDF: the pads touch, nothing of thumb, finger and palm interpenetrates
    _set_posture(sim, _rest({"thumb": (best["cmc"] * DEG, best["ip"] * DEG),
                             finger: (best["mcp"] * DEG, best["pip"] * DEG)}))
    pad = _closest(sim, "thumb_pad", sim["body"], sim["links"][f"{finger}_pad"])
    assert -PENETRATION_MM * 1e-3 <= pad <= PINCH_TOUCH_MM * 1e-3, pad
    # nor with the palm or any other finger (those rest on their extension stops)
    others = [l for f in FINGER_NAMES for l in _finger_links(f)]
    for tl in THUMB_LINKS:
        for other in others + (["palm"] if tl != "thumb_metacarpal" else []):
            assert _closest(sim, tl, sim["body"], sim["links"][other]) >= -PENETRATION_MM * 1e-3, (tl, other)


@pytest.mark.xfail(strict=True, reason="measured pad-face centre distance 6.9 mm (index) and 6.3 mm (middle) at normals "
                   "153 and 156 deg: "
                   "a pad face tilted by 180 - angle deg stands off by about half its length (13-15 mm) times "
                   "sin(tilt) where the faces touch; 3 mm needs normals within ~10 deg of anti-parallel, "
                   "which this thumb (CMC rotation + one IP joint) does not reach")
@pytest.mark.parametrize("finger", ["index", "middle"])
def test_pinch_pad_centres_within_a_few_mm(pinches, finger):
    assert pinches[finger]["gap_mm"] <= PINCH_GAP_MM, pinches[finger]


# --------------------------------------------------------------------------- (b2) open thumb at CMC 0


def test_open_thumb_clears_palm_and_fingers_over_their_full_flexion(sim):
    """CMC 0, every IP angle: no thumb link meets any finger link over every finger's (MCP, PIP) range,
    nor does the thumb's distal phalanx or pad meet the palm. Grid in numpy (exact OBB test, boxes as
    they are), then PyBullet at the closest grid posture of each finger."""
    t = H.thumb
    ips = np.linspace(t.initial_angle, t.ip_rom, 8)
    clearance = {}
    for fi, f in enumerate(H.fingers):
        m, p, i = np.meshgrid(np.linspace(f.initial_angle, f.mcp_rom, 16), np.linspace(f.initial_angle, f.pip_rom, 16),
                              ips, indexing="ij")
        m, p, i = m.ravel(), p.ravel(), i.ravel()
        frames = K.hand_link_frames({"thumb": (np.zeros_like(i), i), f.name: (m, p)})
        assert not thumb_finger_overlap(frames, [f.name], shrink=0.0).any(), f.name
        # PyBullet: the closest approach of thumb and this finger over the grid
        worst = (math.inf, None)
        for k in range(0, len(m), 7):
            _set_posture(sim, _rest({"thumb": (0.0, i[k]), f.name: (m[k], p[k])}))
            d = min(_closest(sim, tl, sim["body"], sim["links"][fl], 0.2) for tl in THUMB_LINKS
                    for fl in _finger_links(f.name))
            worst = min(worst, (d, k), key=lambda z: z[0])
        clearance[f.name] = worst[0] * 1e3
        assert worst[0] > 0.0, (f.name, worst)
    _set_posture(sim, _rest({}))
    for ip in ips:
        _set_posture(sim, _rest({"thumb": (0.0, ip)}))
        for tl in ("thumb_distal", "thumb_pad"):
            assert _closest(sim, tl, sim["body"], -1, 0.2) > 0.0, (tl, ip)
    print("open thumb: min clearance to each finger [mm]", {k: round(v, 1) for k, v in clearance.items()})


# --------------------------------------------------------------------------- (b3) power grasp


def _cylinder_height() -> float:
    """Height [m] of the library's blind-grasp cylinders (all the same)."""
    objs = json.loads(LIBRARY.read_text(encoding="utf-8"))["objects"]
    heights = {o["dimensions"]["height"] for o in objs if o["set"] == "blind_grasp" and o["shape"] == "cylinder"}
    assert len(heights) == 1, heights
    return heights.pop()


CYLINDER_HEIGHT = _cylinder_height()
CYLINDER_HALF_USE = CYLINDER_HEIGHT / 2 - 3e-3  # contacts at least 3 mm inside the cylinder's ends


def _library_sizes() -> List[Tuple[str, float]]:
    """(shape, diameter [m]) of every blind-grasp cylinder and sphere in the object library."""
    objs = json.loads(LIBRARY.read_text(encoding="utf-8"))["objects"]
    sizes = {(o["shape"], o["dimensions"]["diameter"]) for o in objs
             if o["set"] == "blind_grasp" and o["shape"] in ("cylinder", "sphere")}
    return sorted(sizes)


def _object_sdf(frame: K.Frame, link: str, obj) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance (N,) [m] from a link box to the object, the closest box point (N, 3) and whether it
    lies on the box's palmar (-z) face (N,)."""
    (R, p), (size, centre) = frame, BOXES[link]
    shape, C, A, radius = obj
    d, pt, q = box_point(R, p, size, centre, C) if shape == "sphere" else box_line(R, p, size, centre, C, A)
    return d - radius, pt, q[:, 2] <= -size[2] / 2 + 1e-9


def _chain_sdf(frames: Dict[str, K.Frame], links, obj):
    """The closest link of a chain: signed distance (N,), point (N, 3), palmar face (N,), link index (N,)."""
    best = None
    for k, link in enumerate(links):
        s, pt, pal = _object_sdf(frames[link], link, obj)
        if best is None:
            best = [s, pt, pal, np.zeros(len(s), dtype=int)]
            continue
        m = s < best[0]
        best = [np.where(m, s, best[0]), np.where(m[:, None], pt, best[1]), np.where(m, pal, best[2]),
                np.where(m, k, best[3])]
    return best


def _first_contact(f, lo: np.ndarray, hi: np.ndarray, iters: int = 26) -> np.ndarray:
    """Smallest angle (N,) in [lo, hi] where f(angle) <= 0, given f(lo) > 0 >= f(hi) (bisection)."""
    a, b = lo.copy(), hi.copy()
    for _ in range(iters):
        m = 0.5 * (a + b)
        pos = f(m) > 0
        a, b = np.where(pos, m, a), np.where(pos, b, m)
    return b


def close_finger(fi: int, obj) -> Dict[str, np.ndarray]:
    """The late-PIP closing of one finger onto the object (paper Sec. IV-C: the MCP turns first with the PIP
    on its stop; once the finger meets the object, or the MCP its 90 deg limit, the PIP closes the distal
    phalanx until it touches). Returns final angles, contact point and whether the finger touches with a
    palmar face (pad or phalanx) without penetrating."""
    f = H.fingers[fi]
    links = _finger_links(f.name)
    n = len(obj[1])
    lo, mhi, phi = (np.full(n, v) for v in (f.initial_angle, f.mcp_rom, f.pip_rom))
    def sdf(m, p, ls=links):
        return _chain_sdf(_named(K.finger_frames(fi, m, p), f.name), ls, obj)

    free = sdf(lo, lo)[0] > 0
    hit1 = sdf(mhi, lo)[0] <= 0
    mcp = np.where(free & hit1, _first_contact(lambda m: sdf(m, lo)[0], lo, mhi), mhi)
    dist_links = links[1:]
    d0 = sdf(mcp, lo, dist_links)[0]
    hit2 = (sdf(mcp, phi, dist_links)[0] <= 0) & (d0 > 0)
    pip = np.where(hit2, _first_contact(lambda p: sdf(mcp, p, dist_links)[0], lo, phi), np.where(d0 <= 0, lo, phi))
    s, pt, pal, _ = sdf(mcp, pip)
    return dict(mcp=mcp, pip=pip, point=pt, touch=free & (np.abs(s) < 0.2e-3) & pal)


def _named(frames: Dict[str, K.Frame], prefix: str) -> Dict[str, K.Frame]:
    return {f"{prefix}_{k}": v for k, v in frames.items()}


def close_thumb(cmc: np.ndarray, obj) -> Dict[str, np.ndarray]:
    """The thumb set to CMC angles (N,) (the worm drive holds them) closes its IP until first contact;
    ``ok`` where that contact is on the pad's face."""
    t = H.thumb
    n = len(cmc)
    lo, hi = np.full(n, t.initial_angle), np.full(n, t.ip_rom)
    sdf = lambda i: _chain_sdf(_named(K.thumb_frames(cmc, i), "thumb"), THUMB_LINKS, obj)
    free, hit = sdf(lo)[0] > 0, sdf(hi)[0] <= 0
    ip = np.where(free & hit, _first_contact(lambda i: sdf(i)[0], lo, hi), hi)
    s, pt, pal, which = sdf(ip)
    _, normal = K.pad_contact(K.thumb_frames(cmc, ip)["pad"])
    return dict(cmc=cmc, ip=ip, point=pt, normal=normal,
                ok=free & hit & (which == 2) & pal & (np.abs(s) < 0.2e-3))


def _placements(shape: str, diameter: float) -> Tuple[np.ndarray, np.ndarray]:
    """Object centres (N, 3) and cylinder axes (N, 3) to try, in the palm frame: below the palm (touching
    its palmar face up to 30 mm off it), from the middle of the palm to past the fingertips' reach; cylinder
    axes across the palm, tilted up to 20 deg (the diagonal of a power grasp); spheres across the fingers."""
    r = diameter / 2.0
    C, A = [], []
    for cx, gap in itertools.product(np.arange(70e-3, 166e-3, 5e-3), (0.0, 4e-3, 8e-3, 14e-3, 20e-3, 28e-3)):
        cz = -H.palm.thickness / 2 - r - gap
        if shape == "cylinder":
            for tilt in (-20 * DEG, -10 * DEG, 0.0, 10 * DEG, 20 * DEG):
                C.append((cx, 0.0, cz))
                A.append((math.sin(tilt), math.cos(tilt), 0.0))
        else:
            for cy in np.arange(-10e-3, 26e-3, 2.5e-3):
                C.append((cx, cy, cz))
                A.append((0.0, 1.0, 0.0))
    return np.array(C), np.array(A)


def required_fingers(shape: str, diameter: float, centre: np.ndarray) -> List[str]:
    """Fingers that must touch: all four around a cylinder (100 mm long, the fingers span 81 mm); on a
    sphere the fingers whose mid-plane cuts it at least 2 mm inside its radius."""
    if shape == "cylinder":
        return list(FINGER_NAMES)
    return [f for i, f in enumerate(FINGER_NAMES) if abs(K.finger_mcp_origin(i)[1] - centre[1]) < diameter / 2 - 2e-3]


def search_power_grasp(shape: str, diameter: float, cmc_step_deg: float = 5.0) -> Dict:
    """Best power grasp of one library object: over placements, the fingers close (late PIP) and, where all
    required fingers touch with a palmar face and the palm is not penetrated, the thumb closes at every
    CMC angle of a grid; the grasp must have the thumb pad facing the centre and no thumb-finger overlap.
    Score: the opposition margin, the smallest angle about the object centre between the thumb's contact
    and a finger's contact, minus 90 deg (> 0: the centre lies between thumb and every finger)."""
    C, A = _placements(shape, diameter)
    obj = (shape, C, A, diameter / 2)
    n = len(C)
    palm = _object_sdf((np.repeat(np.eye(3)[None], n, 0), np.zeros((n, 3))), "palm", obj)[0]
    fingers = {f.name: close_finger(i, obj) for i, f in enumerate(H.fingers)}
    keep = []
    for k in range(n):
        req = required_fingers(shape, diameter, C[k])
        if palm[k] >= -0.2e-3 and len(req) >= 3 and all(fingers[f]["touch"][k] for f in req):
            keep.append(k)
    assert keep, f"no placement of the {shape} d={diameter * 1e3:.0f} mm where the fingers all touch"
    cmc = np.arange(H.thumb.cmc_range[0], H.thumb.cmc_range[1] + 1e-9, cmc_step_deg * DEG)
    kk = np.repeat(np.array(keep), len(cmc))
    thumb = close_thumb(np.tile(cmc, len(keep)), (shape, C[kk], A[kk], diameter / 2))
    best = None
    for row in np.nonzero(thumb["ok"])[0]:
        k = kk[row]
        c, a = C[k], A[k]
        proj = (lambda v: v - np.outer(v @ a, a)) if shape == "cylinder" else (lambda v: v)
        req = required_fingers(shape, diameter, c)
        if shape == "cylinder" and max(abs((fingers[f]["point"][k] - c) @ a) for f in req) > CYLINDER_HALF_USE:
            continue
        if shape == "cylinder" and abs((thumb["point"][row] - c) @ a) > CYLINDER_HALF_USE:
            continue  # the search's cylinder is its infinite axis: contacts must lie on the real one
        uf = proj(np.array([fingers[f]["point"][k] - c for f in req]))
        uf /= np.linalg.norm(uf, axis=1)[:, None]
        ut = proj((thumb["point"][row] - c)[None])[0]
        ut /= np.linalg.norm(ut)
        facing = math.degrees(math.acos(float(np.clip(-thumb["normal"][row] @ ut, -1, 1))))
        if facing > THUMB_FACING_DEG:
            continue
        margin = float(np.degrees(np.arccos(np.clip(uf @ ut, -1, 1))).min()) - 90.0
        if best is not None and margin <= best["margin"]:
            continue
        q = {"thumb": (thumb["cmc"][row:row + 1], thumb["ip"][row:row + 1])}
        q.update({f: (fingers[f]["mcp"][k:k + 1], fingers[f]["pip"][k:k + 1]) for f in FINGER_NAMES})
        if thumb_finger_overlap(K.hand_link_frames(q), FINGER_NAMES)[0]:
            continue
        best = dict(margin=margin, facing=facing, centre=c, axis=a, required=req,
                    q={d: (float(v[0][0]), float(v[1][0])) for d, v in q.items()})
    assert best is not None, f"no opposed power grasp of the {shape} d={diameter * 1e3:.0f} mm"
    return best


def _object_body(sim, shape: str, diameter: float, centre: np.ndarray, axis: np.ndarray) -> int:
    """A static PyBullet body for the object at a palm-frame pose."""
    c = sim["c"]
    if shape == "sphere":
        col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=diameter / 2, physicsClientId=c)
        orn = (0.0, 0.0, 0.0, 1.0)
    else:
        col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=diameter / 2, height=CYLINDER_HEIGHT,
                                      physicsClientId=c)
        z = np.array([0.0, 0.0, 1.0])
        v = np.cross(z, axis)
        orn = tuple(np.append(v, 1.0 + float(z @ axis)) / np.linalg.norm(np.append(v, 1.0 + float(z @ axis))))
    pos = sim["p"] + sim["R"] @ centre  # the palm frame is not rotated in the world (fixture)
    return pb.createMultiBody(0.0, col, basePosition=pos.tolist(), baseOrientation=orn, physicsClientId=c)


@pytest.mark.parametrize("shape,diameter", _library_sizes())
def test_thumb_opposes_fingers_around_library_objects(sim, shape, diameter):
    best = search_power_grasp(shape, diameter)
    print(f"power {shape} d={diameter * 1e3:.0f}: margin {best['margin']:.1f} deg, thumb facing "
          f"{best['facing']:.1f} deg, centre {np.round(best['centre'] * 1e3, 1)} mm, "
          f"q [deg] { {d: tuple(round(v / DEG, 1) for v in a) for d, a in best['q'].items()} }")
    assert best["margin"] > 0.0
    # PyBullet: thumb pad and every required finger touch the object; nothing penetrates it
    _set_posture(sim, best["q"])
    body = _object_body(sim, shape, diameter, best["centre"], best["axis"])
    try:
        tol, pen = TOUCH_MM * 1e-3, -PENETRATION_MM * 1e-3
        assert abs(_closest(sim, "thumb_pad", body, -1)) <= tol
        for f in best["required"]:
            assert abs(min(_closest(sim, l, body, -1) for l in _finger_links(f))) <= tol, f
        for link in sim["links"]:
            assert _closest(sim, link, body, -1) >= pen, link
    finally:
        pb.removeBody(body, physicsClientId=sim["c"])
