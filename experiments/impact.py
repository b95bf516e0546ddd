"""Fig. 13(b, c): hammer impacts and a pull-out on a grasped cylinder, seen through the tendon tension
(Section V-C, the hand-level half of the disturbance experiment; the finger-level half is
:mod:`experiments.disturbance`).

Each trial (seeded, ``randomise=True``, sensor noise on): the rule-based hand controller
(:class:`experiments._controllers.RuleBasedHandGrasp`, the coordinator's grasp layer on the device)
power-grasps the rigid 50 mm cylinder standing on the table and holds it there (:data:`HOLD_ON`: the host
confirms LIFTED without moving the arm, so the hand is in HOLDING with every finger in HOLD watching its
tension, :meth:`policies.state_machine.FingerStateMachine._watch_disturbance`; the 5 cm lift, ``"air"``,
loses the cylinder on the thumb as committed). Then, in this order:

1. **Quiet hold** (no disturbance): every FORCED_EXTENSION / FORCED_FLEXION / SUPPORT_LOST is a false
   alarm; the rate is pooled over all trials in events per minute (target <= 1 / min).
2. **Hammer impacts** (Fig. 13b): short, large forces on the cylinder's ulnar end (below the little
   finger), one per 1 s slot at a random time, random size, direction and point (:func:`draw_impact`).
   The physics decides what each finger does; the ground truth is the finger's joint motion
   Delta(q_mcp + q_pip) over the detection window (its peak, signed: + flexion, - extension; "moved" if
   |peak| >= :data:`MOVE_DEG`). An impact is *detected with the right direction* when an ulnar finger
   (ring, little) reports its own motion within :data:`DETECT_WINDOW` ticks (flexion: FORCED_FLEXION or
   SUPPORT_LOST, the tension fell; extension: FORCED_EXTENSION, the tension rose) and no ulnar finger
   reports only the other direction (:func:`score_impact`). Target >= 90 % of the impacts that moved an
   ulnar finger (a tap toward the palm is stopped by the palm and moves no finger: those are scored
   apart, as silent or not); the rate over all impacts is reported beside it.
3. **Release by a pull** (Fig. 13c): a slowly ramped force pulls the object away from the palm, into the
   finger pads, until it leaves the hand; released = no finger touches it (ground truth contact forces).
   Detected when the hand reports DROPPED (SUPPORT_LOST on two fingers: the tension drops sharply once the
   object is gone and the fingers flex freely).

The paper's Fig. 13(b) names the 3rd-5th fingers (middle, ring, little); the score uses the ulnar pair
ring and little (the issue's target) and the report lists the middle finger beside them.

The HandGrasp task ends an episode on success, a drop or at 12 s; this experiment keeps stepping the env
past that, as a measurement bench (the task's termination flags are ignored, the physics is not).

Measured (full run, 24 trials, thumb as of effd33e): every trial grasped and held the cylinder; 21 of 24
first taps moved an ulnar finger >= 1 deg (16 flexed one, Fig. 13b), 47.6 % of those detected with the right
direction (target 90 %; later taps 47.6 % too); quiet holding 378 reports in 144 s (157 / min, target
<= 1 / min): on the table the grasp keeps creeping (the thumb pad's ~78 N against ~9 N per finger) and
the tensions wander across the +-1 N band; every one of 23 pull-outs was released at the pull and
detected (DROPPED 1 ms before to 21 ms after the last finger contact, median 11 ms). Misses: a tap can flex
ring or little by 1-4 deg (joint sum) while its tension moves by less than 1 N (the underactuated finger
reconfigures around the object: MCP and PIP move in opposite senses).

    python -m experiments.impact [--quick] [--out DIR]
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from envs.arm import quat_to_matrix  # noqa: E402
from envs.hand_grasp import HandGraspEnv  # noqa: E402
from envs.tasks.hand_grasp import LIFT_OK, TOUCH_N  # noqa: E402
from hand_urdf.channels import PSF_CHANNELS  # noqa: E402
from policies.coordinator import HAND_THRESHOLDS, Phase  # noqa: E402
from policies.state_machine import Thresholds  # noqa: E402

from ._common import PAPER, out_dir, parse_args, write_summary  # noqa: E402
from ._controllers import RuleBasedHandGrasp  # noqa: E402

NAME = "impact"
OBJECT = "cylinder_d50_rigid"  # the library's 50 mm PA12-like cylinder (the paper's test cylinder)
# where the object is held: "table" (grasped where it stands, the host confirms LIFTED without moving the arm,
# so the hand is in HOLDING with the table under the object) or "air" (lifted 5 cm first, as the paper's
# hand-held cylinder). Measured on the opposing thumb as committed (effd33e): the 5 cm lift loses the
# cylinder in every trial tried (the thumb pad pushes ~74 N against ~6 N per finger and the object slides
# out as the arm accelerates), so the taps are studied on the table
HOLD_ON = "table"
LIFT_HEIGHT = {"table": 0.0, "air": 0.05}  # m, the host's lift before it confirms LIFTED
CONTROL_HZ = 100  # host rate: impact onsets on a 10 ms grid, truth sampled every 10 ms
GRASP_TIMEOUT_S = 12.0  # s to reach HOLDING (oppose 1.6 s, descend 1.5 s, close 1.3 s, load, + 1 s lift in the air)
SETTLE_S = 3.5  # s after HOLDING before the quiet hold: the fingers' baselines are taken (hold_settle, below)
SLOT_S = 1.0  # s per impact: onset in the first half, the window and the recovery after it
DETECT_WINDOW = 300  # ticks after the impact's onset within which a report counts (as experiments.disturbance)
MOVE_DEG = 1.0  # deg of Delta(q_mcp + q_pip): a finger moved (1 deg at the 16.8 mm MCP moment arm is 0.29 mm
# of tendon, ~1.6 N through the 5.44 N/mm SEA: 2.7x the 0.6 N threshold; the taps also give sub-degree
# transients of a few ms, which the 10-tick persistence rejects by design)
PULL_MAX_N = 100.0  # N: the pull's ramp stops here (measured: the power grasp lets go near 40 N)
PULL_MAX_S = 7.0
AFTER_RELEASE_S = 0.5
ULNAR = (PSF_CHANNELS.index("ring"), PSF_CHANNELS.index("little"))
MIDDLE = PSF_CHANNELS.index("middle")
FINGERS = tuple(PSF_CHANNELS.index(n) for n in ("index", "middle", "ring", "little"))
DISTURBANCE_EVENTS = ("FORCED_EXTENSION", "FORCED_FLEXION", "SUPPORT_LOST")
DIRECTION_EVENTS = {"flexion": ("FORCED_FLEXION", "SUPPORT_LOST"), "extension": ("FORCED_EXTENSION",)}
# the disturbance constants of the finger-level machine, changed for the hand as measured; everything else per
# channel as the hand coordinator's (HAND_THRESHOLDS: the fingers' S_rigid). With the defaults (baseline 50 ms
# into HOLD, +-0.6 N) 20 trials gave 521 reports in 200 s of quiet holding (156 / min): after HOLD the
# cylinder creeps ~3.5 mm on the table for ~2.5 s while the grasp's forces settle, leaving offsets of 1-2 N on
# ring and little (blinding them to a tap's flexion: the sign is already held) and the thumb near +0.6 N
# (chattering); after the creep the tensions still step by up to 0.54 N (middle, seed 7) with +-0.13 N noise.
# So the baseline is taken 3 s into HOLD and the thresholds are 1.0 N (a 1 deg motion, MOVE_DEG, is ~1.6 N)
DISTURBANCE: Dict[str, Any] = {"hold_settle": 3000, "dist_extension": 1.0, "dist_flexion": 1.0}
EXPERIMENT_THRESHOLDS: Tuple[Thresholds, ...] = tuple(replace(t, **DISTURBANCE) for t in HAND_THRESHOLDS)


def draw_impact(rng: np.random.Generator) -> Dict[str, float]:
    """One hammer tap: peak force 30-100 N for 2-4 ms (impulse 0.06-0.4 N s), onset 0.1-0.5 s into its
    slot, direction at a uniform angle ``phi`` in the plane across the cylinder's axis (0 deg toward the
    palm, 90 deg toward the fingertips, 180 deg away from the palm), struck 36-48 mm from the centre along
    the axis toward the little finger (the 100 mm cylinder's end below the hand).

    Why these ranges: a hammer tap (a 0.2-0.5 kg head at 0.3-1 m/s) carries 0.06-0.5 N s and its contact
    with a hard polymer lasts 1-5 ms, so peaks of tens to a hundred newtons. Measured on the power grasp
    (thumb pad ~78 N, fingers ~9 N on the 69 g cylinder standing on the table): 0.06-0.1 N s moves no ulnar
    finger by :data:`MOVE_DEG`; 0.2 N s struck away from the palm or toward the wrist (phi 180-300 deg)
    rotates the cylinder's ulnar end and flexes ring and little by 2-12 deg (Fig. 13b), toward the palm or
    the fingertips (0-120 deg) the palm and the fingers stop it (< 1 deg).
    """
    return {"force_N": float(rng.uniform(30.0, 100.0)), "duration_ms": int(rng.integers(2, 5)),
            "phi_deg": float(rng.uniform(0.0, 360.0)), "axial_mm": float(rng.uniform(36.0, 48.0)),
            "onset_s": float(rng.uniform(0.1, 0.5))}


def draw_pull(rng: np.random.Generator) -> Dict[str, float]:
    """The release pull: a force ramped at 15-30 N/s (slow against the tap's 10^4 N/s) away from the palm,
    tilted by +-30 deg toward the fingertips or the wrist, at the object's centre."""
    return {"rate_N_per_s": float(rng.uniform(15.0, 30.0)), "tilt_deg": float(rng.uniform(-30.0, 30.0))}


class _Run:
    """One trial's env, controller and per-step records (truth for scoring only)."""

    def __init__(self, seed: int, thresholds: Tuple[Thresholds, ...]) -> None:
        self.ctrl = RuleBasedHandGrasp(grasp="power", thresholds=thresholds, lift_height=LIFT_HEIGHT[HOLD_ON])
        self.env = HandGraspEnv(objects=OBJECT, control_hz=CONTROL_HZ, device_controller=self.ctrl,
                                randomise=True, sensor_noise=True)
        self.obs, self.info = self.env.reset(seed=seed)
        self.dt = 1.0 / CONTROL_HZ
        self.ticks: List[int] = [0]
        self.theta: List[np.ndarray] = [self.info["q"].sum(axis=1)]  # (5,) rad per step
        self.forces: List[np.ndarray] = [self.info["digit_forces"]]
        self.tension: List[np.ndarray] = []  # (n, 5) N per step, the measured 1 kHz samples
        self.failure: Optional[str] = None

    @property
    def tick(self) -> int:
        return int(self.info["tick"])

    def step(self) -> bool:
        """One control step; False once the simulator has failed (then the trial stops)."""
        if self.failure is not None:
            return False
        self.obs, _, _, trunc, self.info = self.env.step(self.ctrl.act(self.obs, self.dt))
        if "truncation_reason" in self.info and "diverged" in self.info["truncation_reason"]:
            self.failure = self.info["truncation_reason"]
        self.ticks.append(self.tick)
        self.theta.append(self.info["q"].sum(axis=1))
        self.forces.append(self.info["digit_forces"])
        self.tension.append(self.obs["tension"].astype(np.float64))
        return self.failure is None

    def run_for(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.dt))):
            if not self.step():
                return

    def palm_axes(self) -> np.ndarray:
        """R_hand (3, 3): palm frame (x toward the fingers, y toward the thumb side, z dorsal) in the world."""
        return quat_to_matrix(self.info["ee_pose"][1])

    def events(self, names=DISTURBANCE_EVENTS) -> List[Tuple[int, int, str]]:
        """(tick, channel, event) of the fingers' reports, by tick."""
        return sorted((t, c, e) for c, t, e in self.ctrl.record.finger_events if e in names)

    def hand_events(self) -> List[Tuple[int, str, int]]:
        return list(self.ctrl.record.hand_events)


def _touching(run: _Run) -> int:
    """How many of the four fingers touch the object (ground-truth contact force > the task's 0.1 N)."""
    return int(np.sum(run.info["digit_forces"][list(FINGERS)] > TOUCH_N))


def _motion(run: _Run, onset: int, end: int) -> np.ndarray:
    """Peak signed Delta(q_mcp + q_pip) [deg] per channel (5,) over the steps ending in (onset, end], from the
    step before the onset (+ flexion)."""
    ticks = np.asarray(run.ticks)
    theta = np.asarray(run.theta)
    i0 = int(np.searchsorted(ticks, onset, side="right")) - 1
    sel = (ticks > onset) & (ticks <= end)
    if i0 < 0 or not sel.any():
        return np.zeros(len(PSF_CHANNELS))
    d = np.degrees(theta[sel] - theta[i0])
    return d[np.argmax(np.abs(d), axis=0), np.arange(d.shape[1])]


def score_impact(events: List[Tuple[int, int, str]], onset: int, motion_deg: np.ndarray) -> Dict[str, Any]:
    """An impact's detection (module docstring): each ulnar finger's reports in the window against the sign
    of that finger's own motion.

    A finger is *right* when one of its reports in the window names its motion (a tap can give a few-ms
    tension spike of the other sign before the object settles: the report of the net motion counts, the
    spike is logged as ``first``), *contradicting* when it reports only the other direction, or reports
    while it did not move. The impact is detected with the right direction when an ulnar finger is right
    and none contradicts.
    """
    per = {}
    for c in ULNAR + (MIDDLE,):
        inside = [(t, e) for t, ch, e in events if ch == c and onset <= t <= onset + DETECT_WINDOW]
        m = float(motion_deg[c])
        truth = "flexion" if m >= MOVE_DEG else "extension" if m <= -MOVE_DEG else "none"
        hit = next(((t, e) for t, e in inside if truth != "none" and e in DIRECTION_EVENTS[truth]), None)
        first = inside[0][1] if inside else None
        per[PSF_CHANNELS[c]] = {"motion_deg": m, "truth": truth, "event": hit[1] if hit else first,
                                "first": first, "reports": len(inside),
                                "latency_ms": (hit[0] - onset) if hit else None, "right": hit is not None,
                                "contradicts": bool(inside) and hit is None}
    ulnar = [per[PSF_CHANNELS[c]] for c in ULNAR]
    lat = [u["latency_ms"] for u in ulnar if u["right"]]
    return {"fingers": per, "detected": any(u["reports"] for u in ulnar),
            "right_direction": any(u["right"] for u in ulnar) and not any(u["contradicts"] for u in ulnar),
            "ulnar_moved": any(u["truth"] != "none" for u in ulnar),
            "ulnar_flexed": any(u["truth"] == "flexion" for u in ulnar),
            "first_report_right": all(u["first"] is None or u["right"] and u["first"] == u["event"] for u in ulnar),
            "latency_ms": min(lat) if lat else None}


def run_trial(args: Tuple[int, int, float, bool]) -> Dict[str, Any]:
    """Grasp, lift, quiet hold, ``n_impacts`` taps, pull-out: one row of the summary."""
    seed, n_impacts, quiet_s, keep_trace = args  # keep_trace: the measured tension for the figure
    rng = np.random.default_rng(20_000 + seed)
    impacts = [draw_impact(rng) for _ in range(n_impacts)]
    pull = draw_pull(rng)
    run = _Run(seed, EXPERIMENT_THRESHOLDS)
    while run.ctrl.phase != Phase.HOLDING and run.tick * 1e-3 < GRASP_TIMEOUT_S and run.step():
        if run.ctrl.phase == Phase.IDLE and run.ctrl.grasp_sent:
            break  # the grasp gave up (a timeout or an abort released the hand)
    row: Dict[str, Any] = {"seed": seed, "object": OBJECT, "hand_events_grasp": run.hand_events()}
    if run.ctrl.phase != Phase.HOLDING:
        row.update(grasped=False, failure=run.failure, final_phase=Phase(run.ctrl.phase).name)
        run.env.close()
        return row
    holding_tick = run.tick
    ready = next((t for t, e, _ in run.hand_events() if e == "READY"), holding_tick)
    run.run_for(SETTLE_S)
    # held: at least three fingers touch it, and in the air the task's 45 mm of the 5 cm lift (an object that
    # slipped out during the lift is not held)
    held = run.failure is None and _touching(run) >= 3 and (HOLD_ON == "table" or run.info["lift"] >= LIFT_OK)
    row.update(grasped=held, holding_tick=holding_tick, lift_m=float(run.info["lift"]),
               hold_forces_N=run.info["digit_forces"], estimates_rigid=[int(e.rigid) for e in run.ctrl.estimates()],
               hold_baseline_N=[float(e.hold_baseline) for e in run.ctrl.estimates()],
               lift_events=[x for x in run.events() if x[0] >= ready])
    if not held:
        row.update(failure=run.failure or "not lifted", final_phase=Phase(run.ctrl.phase).name,
                   finger_events=run.events(), hand_events=run.hand_events())
        run.env.close()
        return row
    quiet0 = run.tick
    run.run_for(quiet_s)
    quiet1 = run.tick
    ev = run.events()
    row["quiet"] = {"start_tick": quiet0, "end_tick": quiet1, "seconds": (quiet1 - quiet0) * 1e-3,
                    "events": [x for x in ev if quiet0 <= x[0] < quiet1]}
    # ---- hammer taps
    rows = []
    for k, imp in enumerate(impacts):
        slot0 = run.tick
        run.run_for(imp["onset_s"])
        if run.failure is not None or _touching(run) < 3:
            break  # the object has gone (an earlier tap knocked it out): no more taps on it
        r = run.palm_axes()
        phi = np.radians(imp["phi_deg"])
        d = np.cos(phi) * r[:, 2] + np.sin(phi) * r[:, 0]  # +z_p (dorsal) = toward the palm
        offset = -imp["axial_mm"] * 1e-3 * r[:, 1] - 0.025 * d  # the ulnar end, on the struck side
        onset = run.tick
        run.env.push_object(imp["force_N"] * d, imp["duration_ms"] * 1e-3, offset)
        run.run_for(SLOT_S - (run.tick - slot0) * 1e-3)
        motion = _motion(run, onset, onset + DETECT_WINDOW)
        sc = score_impact(run.events(), onset, motion)
        rows.append({**imp, "tap": k, "onset_tick": onset, "impulse_Ns": imp["force_N"] * imp["duration_ms"] * 1e-3,
                     "motion_deg": motion, "object_kept": _touching(run) >= 3, **sc})
    row["impacts"] = rows
    windows = [(x["onset_tick"], x["onset_tick"] + DETECT_WINDOW) for x in rows]
    imp0 = quiet1
    imp1 = run.tick
    row["unexplained_events"] = [x for x in run.events() if imp0 <= x[0] < imp1
                                 and not any(a <= x[0] <= b for a, b in windows)]
    # ---- release by a pull
    row["release"] = _pull(run, pull) if run.failure is None and _touching(run) >= 3 else None
    row["failure"] = run.failure
    row["hand_events"] = run.hand_events()
    row["finger_events"] = run.events()
    if keep_trace:
        row["trace"] = {"tension": np.concatenate(run.tension, axis=0), "quiet": (quiet0, quiet1),
                        "impacts": [x["onset_tick"] for x in rows], "first_tick": 1}
    run.env.close()
    return row


def _pull(run: _Run, pull: Dict[str, float]) -> Dict[str, Any]:
    """Ramp the pull until no finger touches the object, then watch the tension for AFTER_RELEASE_S."""
    r = run.palm_axes()
    tilt = np.radians(pull["tilt_deg"])
    d = -np.cos(tilt) * r[:, 2] + np.sin(tilt) * r[:, 0]  # -z_p: away from the palm, into the pads
    start = run.tick
    released = None
    n = 0
    while released is None and (run.tick - start) * 1e-3 < PULL_MAX_S:
        f = min(PULL_MAX_N, pull["rate_N_per_s"] * (run.tick - start) * 1e-3)
        run.env.push_object(f * d, run.dt)
        if not run.step():
            break
        n += 1
        if _touching(run) == 0:
            released = run.tick
    force_at_release = min(PULL_MAX_N, pull["rate_N_per_s"] * (run.tick - start) * 1e-3)
    run.run_for(AFTER_RELEASE_S)
    end = run.tick
    ev = [x for x in run.events() if start <= x[0] <= end]
    dropped = next((t for t, e, _ in run.hand_events() if e == "DROPPED" and t >= start), None)
    first_lost = next((t for t, c, e in ev if e == "SUPPORT_LOST"), None)
    before = [x for x in ev if released is None or x[0] < released]
    ticks = np.asarray(run.ticks)
    theta = np.asarray(run.theta)
    i0 = int(np.searchsorted(ticks, start, side="right")) - 1
    i1 = int(np.searchsorted(ticks, released if released is not None else end, side="right"))
    ext = np.degrees(theta[i0:i1] - theta[i0]).min(axis=0) if i1 > i0 else np.zeros(len(PSF_CHANNELS))
    base = np.array([float(e.hold_baseline) for e in run.ctrl.estimates()])
    t_after = np.concatenate(run.tension, axis=0)[-1]
    return {**pull, "start_tick": start, "released_tick": released, "force_at_release_N": force_at_release,
            "dropped_tick": dropped, "first_support_lost_tick": first_lost,
            "detected": dropped is not None and released is not None and dropped <= released + DETECT_WINDOW,
            "latency_ms": (dropped - released) if (dropped is not None and released is not None) else None,
            "extension_before_release_deg": ext, "events_before_release": before, "events": ev,
            "tension_after_over_baseline": t_after / np.where(base > 0, base, np.nan)}


def plot(row: Dict[str, Any], path: Path) -> None:
    """Fig. 13(b, c) for one trial: the five measured tensions, impact onsets and the fingers' reports."""
    tr = row["trace"]
    tension = tr["tension"]
    t = (np.arange(tension.shape[0]) + tr["first_tick"]) * 1e-3
    rel = row["release"]
    spans = [("(b) quiet hold and hammer impacts", tr["quiet"][0] - 200,
              rel["start_tick"] if rel else int(t[-1] * 1e3))]
    if rel:
        spans.append(("(c) pull-out: release", rel["start_tick"] - 200, int(t[-1] * 1e3)))
    fig, axes = plt.subplots(len(spans), 1, figsize=(10, 3.6 * len(spans)))
    axes = np.atleast_1d(axes)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    marks = {"FORCED_EXTENSION": "^", "FORCED_FLEXION": "v", "SUPPORT_LOST": "x"}
    q0, q1 = tr["quiet"]
    quiet = (t * 1e3 >= q0) & (t * 1e3 < q1)
    for ax, (title, a, b) in zip(axes, spans):
        sel = (t * 1e3 >= a) & (t * 1e3 <= b)
        # (b): each channel's change from its quiet-hold median, so that the taps' ~1 N steps show
        ref = np.median(tension[quiet], axis=0) if title.startswith("(b)") else np.zeros(tension.shape[1])
        for c, name in enumerate(PSF_CHANNELS):
            ax.plot(t[sel], tension[sel, c] - ref[c], lw=0.8, color=colours[c], label=name)
        for k in tr["impacts"]:
            if a <= k <= b:
                ax.axvline(k * 1e-3, color="k", ls="--", lw=0.8)
        for tick, c, e in row["finger_events"]:
            if a <= tick <= b:
                i = min(max(tick - tr["first_tick"], 0), tension.shape[0] - 1)
                ax.plot(tick * 1e-3, tension[i, c] - ref[c], marks[e], color=colours[c], ms=7, mfc="none")
        if rel and rel["released_tick"] and a <= rel["released_tick"] <= b:
            ax.axvline(rel["released_tick"] * 1e-3, color="tab:red", ls=":", lw=1.2, label="released (truth)")
        if title.startswith("(b)"):
            ax.axvspan(q0 * 1e-3, q1 * 1e-3, color="0.93", label="quiet hold")
        ax.set_title(f"{title}; dashed: impacts, ^ forced extension, v forced flexion, x support lost", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("tension change from the quiet hold [N]" if title.startswith("(b)") else "measured tension [N]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summarise(rows: List[Dict[str, Any]], quick: bool) -> Dict[str, Any]:
    """Pooled figures of all trials beside the targets (and the paper's qualitative Fig. 13b, c)."""
    held = [r for r in rows if r["grasped"]]
    imps = [i for r in held for i in r["impacts"]]
    # the headline is each trial's first tap: a tap that rotates the cylinder leaves the fingers' tensions
    # shifted from the baseline taken once in HOLD, and a later tap in the same direction only prolongs
    # the reported deviation (the machine reports a sign once per run of it): later taps are scored apart
    later = [i for i in imps if i["tap"] > 0 and i["ulnar_moved"]]
    imps = [i for i in imps if i["tap"] == 0]
    moved = [i for i in imps if i["ulnar_moved"]]
    quiet_s = sum(r["quiet"]["seconds"] for r in held)
    quiet_n = sum(len(r["quiet"]["events"]) for r in held)
    rel = [r["release"] for r in held if r["release"] is not None]
    lat = [i["latency_ms"] for i in moved if i["latency_ms"] is not None]
    rate = lambda xs: float(np.mean(xs)) if xs else None  # noqa: E731
    by_truth = {}
    for name in ("ring", "little", "middle"):
        for truth in ("flexion", "extension", "none"):
            sel = [i["fingers"][name] for i in imps if i["fingers"][name]["truth"] == truth]
            by_truth[f"{name}_{truth}"] = {"n": len(sel), "right": rate([f["right"] for f in sel]),
                                           "reported": rate([f["event"] is not None for f in sel])}
    s = {
        "experiment": NAME, "quick": quick, "object": OBJECT, "held": {"table": "on the table where it stood (phase HOLDING, no lift)",
                                                         "air": "lifted 5 cm, in the air (phase HOLDING)"}[HOLD_ON],
        "paper": PAPER["impact_fig13"],
        "trials": len(rows), "trials_grasped": len(held),
        "impacts": len(imps), "taps_total": len(imps) + len([i for r in held for i in r["impacts"] if i["tap"] > 0]),
        "impacts_moving_ulnar": len(moved),
        "detection_with_right_direction_rate": rate([i["right_direction"] for i in moved]),
        "detection_with_right_direction_rate_all_impacts": rate([i["right_direction"] for i in imps]),
        "silent_when_ulnar_unmoved_rate": rate([not i["detected"] for i in imps if not i["ulnar_moved"]]),
        "later_taps_moving_ulnar": len(later),
        "later_taps_detection_with_right_direction_rate": rate([i["right_direction"] for i in later]),
        "first_report_right_rate": rate([i["first_report_right"] for i in moved]),
        "detection_rate": rate([i["detected"] for i in imps]),
        "ulnar_moved_rate": rate([i["ulnar_moved"] for i in imps]),
        "ulnar_flexed_rate": rate([i["ulnar_flexed"] for i in imps]),
        "object_kept_rate": rate([i["object_kept"] for i in imps]),
        "latency_ms": {"mean": rate(lat), "median": float(np.median(lat)) if lat else None,
                       "max": float(np.max(lat)) if lat else None},
        "per_finger": by_truth,
        "quiet_hold_s": quiet_s, "quiet_false_alarms": quiet_n,
        "false_alarms_per_min": quiet_n / (quiet_s / 60.0) if quiet_s > 0 else None,
        "lift_events": sum(len(r["lift_events"]) for r in held),
        "unexplained_events_during_impacts": sum(len(r["unexplained_events"]) for r in held),
        "releases": len(rel),
        "release_detection_rate": rate([x["detected"] for x in rel]),
        "release_latency_ms": [x["latency_ms"] for x in rel],
        "release_force_N": [x["force_at_release_N"] for x in rel],
        "release_extension_before_deg": [x["extension_before_release_deg"] for x in rel],
        "tension_after_release_over_baseline": [x["tension_after_over_baseline"] for x in rel],
        "thresholds": {k: getattr(EXPERIMENT_THRESHOLDS[0], k) for k in (
            "hold_settle", "dist_extension", "dist_flexion", "support_lost_fraction", "dist_persist")},
        "default_thresholds": {k: getattr(Thresholds(), k) for k in (
            "hold_settle", "dist_extension", "dist_flexion", "support_lost_fraction", "dist_persist")},
        "targets": {"detection_with_right_direction_min": 0.9, "false_alarms_per_min_max": 1.0},
        "trials_rows": [{k: v for k, v in r.items() if k != "trace"} for r in rows],
    }
    s["checks"] = {
        "detection_at_least_90pct": s["detection_with_right_direction_rate"] is not None
        and s["detection_with_right_direction_rate"] >= 0.9,
        "false_alarms_at_most_1_per_min": s["false_alarms_per_min"] is not None and s["false_alarms_per_min"] <= 1.0,
        "every_release_detected": bool(rel) and all(x["detected"] for x in rel),
    }
    return s


def report(s: Dict[str, Any]) -> str:
    f = lambda v, spec=".1%": "n/a" if v is None else format(v, spec)  # noqa: E731
    lines = ["# Impacts and release on a grasped cylinder (Fig. 13b, c)", "",
             f"{s['trials_grasped']}/{s['trials']} randomised trials grasped the {s['object']} and held it "
             f"{s['held']}; {s['impacts']} first hammer taps of a trial on its ulnar end, {s['quiet_hold_s']:.1f} s of quiet holding, "
             f"{s['releases']} pull-outs. Paper: {s['paper']['b']}; {s['paper']['c']}.", "",
             "| figure | ours | target |", "|---|---|---|",
             f"| impacts that moved an ulnar finger >= {MOVE_DEG} deg | {s['impacts_moving_ulnar']} "
             f"({f(s['ulnar_moved_rate'])}) | |",
             f"| of those, detected with the right direction (ring, little) | "
             f"{f(s['detection_with_right_direction_rate'])} | >= 90 % |",
             f"| of those, the first report already right (no opposite spike) | {f(s['first_report_right_rate'])} | |",
             f"| all impacts detected with the right direction | "
             f"{f(s['detection_with_right_direction_rate_all_impacts'])} | |",
             f"| impacts that moved no ulnar finger and got no ulnar report | "
             f"{f(s['silent_when_ulnar_unmoved_rate'])} | |",
             f"| impacts with any ulnar report | {f(s['detection_rate'])} | |",
             f"| later taps of a trial (after a first tap shifted the tensions), moving an ulnar finger, "
             f"detected with the right direction | {s['later_taps_moving_ulnar']}: "
             f"{f(s['later_taps_detection_with_right_direction_rate'])} | |",
             f"| impacts that flexed an ulnar finger (Fig. 13b) | {f(s['ulnar_flexed_rate'])} | |",
             f"| object kept after the tap | {f(s['object_kept_rate'])} | |",
             f"| latency mean / median / max [ms] | {f(s['latency_ms']['mean'], '.0f')} / "
             f"{f(s['latency_ms']['median'], '.0f')} / {f(s['latency_ms']['max'], '.0f')} | |",
             f"| false alarms in quiet holding | {s['quiet_false_alarms']} in {s['quiet_hold_s']:.1f} s = "
             f"{f(s['false_alarms_per_min'], '.2f')} / min | <= 1 / min |",
             f"| reports during the lift (before the quiet hold) | {s['lift_events']} | |",
             f"| reports outside every impact window | {s['unexplained_events_during_impacts']} | |",
             f"| releases detected (DROPPED within {DETECT_WINDOW} ms) | {f(s['release_detection_rate'])} | all |",
             f"| release latency [ms] | {s['release_latency_ms']} | |", "",
             "Per finger and true motion (first report in the window is the right one):", "",
             "| finger, true motion | n | right | reported |", "|---|---|---|---|"]
    for k, v in s["per_finger"].items():
        lines.append(f"| {k} | {v['n']} | {f(v['right'])} | {f(v['reported'])} |")
    lines += ["", f"Thresholds: {s['thresholds']} (finger-level defaults {s['default_thresholds']}).", "",
              "![impact](impact.png)", ""]
    return "\n".join(lines)


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "hammer impacts and release on a grasped cylinder")
    directory = out_dir(args.out, NAME)
    n_trials, n_impacts, quiet_s = (4, 1, 1.5) if args.quick else (24, 2, 6.0)
    jobs = [(s, n_impacts, quiet_s, True) for s in range(n_trials)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows: List[Dict[str, Any]] = list(tqdm(pool.map(run_trial, jobs), total=len(jobs), desc="trials"))
    summary = summarise(rows, args.quick)
    write_summary(directory, summary)
    # the figure: the first trial (by seed) that went through taps and a pull-out, else any traced one
    traced = next((r for r in rows if "trace" in r and r["impacts"] and r["release"]),
                  next((r for r in rows if "trace" in r), None))
    if traced is not None:
        plot(traced, directory / "impact.png")
    text = report(summary)
    (directory / "report.md").write_text(text)
    print(text)
    return summary


if __name__ == "__main__":
    main()
