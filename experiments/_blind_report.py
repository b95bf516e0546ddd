"""The blind-grasp experiment's analysis: recognition (cross-validation and the held-out check), the
summary with targets and the paper's figures beside, ``report.md`` and the figures (issue 10 items 4, 6).

Inputs are the trials' JSON summaries and arrays (:mod:`experiments._blind_trial`). Recognition is the
paper's two-stage k-NN (Section V-D, Fig. 15; :mod:`policies.recognition`): geometry from the nine
estimated joint angles (eqs. (10)-(11)), then stiffness within the geometry from the averaged relative
stiffness (eq. (13)). A trial without a feature (no grasp, or a finger that never touched) is a
recognition failure, counted apart and listed; cross-validation runs on the trials that have one.

Targets (issue 10 item 6): blind-grasp success >= 0.95 over the training trials; geometry accuracy
>= 0.953 (the paper's 95.3 %, goal 0.98); stiffness accuracy within each geometry >= 0.90 (the paper:
about 0.80 on cylinders, "high" on cones and spheres).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from policies.recognition import ANGLES, ObjectRecognizer, cross_validate  # noqa: E402

from ._common import PAPER  # noqa: E402

PB = PAPER["blind_grasp"]
TARGETS = {"success_rate": 0.95, "geometry_accuracy": 0.953, "geometry_goal": 0.98, "stiffness_accuracy": 0.90}
FIGURES = {
    "confusion_geometry.png": "Geometry recognition by cross-validation: each row is a true geometry, its cells "
                              "the share recognised as each column (counts annotated); a full diagonal is 100 %.",
    "confusion_stiffness.png": "Stiffness recognition within each geometry (the second stage, on the grasps "
                               "whose geometry was recognised right), one panel per geometry as in Fig. 15 b-h.",
    "posture.png": "The nine joint angles estimated from tendon excursions against the true ones 0.2 s after "
                   "READY: how well the grasp posture, the geometry feature, is reconstructed.",
    "tension_traces.png": "The five channels' tension over a few episodes with the locating disturbance "
                          "(found) and the grasp's READY marked: the proprioceptive signal behind both.",
    "sweep_paths.png": "Top view of the TCP paths with the objects' true (o) and located (x) positions: where "
                       "the hand searched and how well it localised.",
}
N_EXAMPLES = 4  # trials shown in the posture and tension figures


# ---------------------------------------------------------------------------------------------- helpers
def _rate(k: int, n: int, target: Optional[float] = None, paper: Optional[float] = None) -> Dict[str, Any]:
    r = None if n == 0 else k / n
    out: Dict[str, Any] = {"measured": r, "count": k, "of": n}
    if target is not None:
        out["target"] = target
        out["meets_target"] = r is not None and r >= target
    out["paper"] = paper
    return out


def _stats(values: Sequence[Optional[float]]) -> Dict[str, Any]:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {"n": 0, "median": None, "min": None, "max": None}
    return {"n": int(v.size), "median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


def features_table(rows: Sequence[Dict[str, Any]]) -> Tuple[np.ndarray, np.ndarray, np.ndarray, List[Dict]]:
    """(x (n, 10), geometry (n,), stiffness (n,), the rows that have a feature) of trial summaries."""
    have = [r for r in rows if r.get("features") is not None]
    x = np.asarray([r["features"] for r in have], dtype=float).reshape(len(have), -1)
    return x, np.asarray([r["category"] for r in have], dtype=str), np.asarray([r["material"] for r in have],
                                                                                 dtype=str), have


def _paper_stiffness(geometry: str) -> Optional[float]:
    """The paper's stiffness accuracy of a geometry: a figure only for cylinders (about 0.80)."""
    return PB["cylinder_stiffness_accuracy_approx"] if geometry.startswith("cylinder") else None


# ------------------------------------------------------------------------------------------ recognition
def recognition(train: Sequence[Dict[str, Any]], held: Sequence[Dict[str, Any]],
                folds: int, seed: int = 0) -> Tuple[Dict[str, Any], Optional[ObjectRecognizer]]:
    """Cross-validation on the training trials with a feature, then the recognizer fitted on all of them
    and tested on the held-out trials. Returns (the summary's ``recognition`` block, the fitted recognizer
    or None when there are fewer than k = 3 featured training trials)."""
    x, g, s, have = features_table(train)
    missing = [r for r in train if r.get("features") is None]
    held_missing = [_key(r) for r in held if r.get("features") is None]
    out: Dict[str, Any] = {"recognition_failures": {"count": len(missing) + len(held_missing),
                                                    "train": [_key(r) for r in missing], "held_out": held_missing}}
    # stratified k-fold needs every geometry in every fold: no more folds than the smallest class
    counts = [int(np.sum(g == c)) for c in np.unique(g)] if len(g) else [0]
    k = min(folds, min(counts))
    cv: Dict[str, Any] = {"folds_requested": folds, "folds": k, "n": len(have), "left_out": len(missing)}
    if k >= 2 and len(have) >= 3:
        r = cross_validate(x, g, s, folds=k, seed=seed)
        cv["geometry_accuracy"] = {"measured": r["geometry_accuracy"], "target": TARGETS["geometry_accuracy"],
                                   "goal": TARGETS["geometry_goal"], "paper": PB["geometry_accuracy"],
                                   "meets_target": r["geometry_accuracy"] >= TARGETS["geometry_accuracy"],
                                   "meets_goal": r["geometry_accuracy"] >= TARGETS["geometry_goal"]}
        cv["geometry_labels"], cv["geometry_confusion"] = r["geometry_labels"], r["geometry_confusion"]
        cv["stiffness"] = {}
        for geo, st in r["stiffness"].items():
            acc = st["accuracy"]
            cv["stiffness"][geo] = {"measured": acc, "target": TARGETS["stiffness_accuracy"],
                                    "paper": _paper_stiffness(geo),
                                    "meets_target": acc is not None and acc >= TARGETS["stiffness_accuracy"],
                                    "n": st["n"], "labels": st["labels"], "confusion": st["confusion"]}
        cv["all_stiffness_meet_target"] = all(v["meets_target"] for v in cv["stiffness"].values())
    else:
        cv["skipped"] = f"too few featured trials per geometry for {folds}-fold CV (smallest class {min(counts)})"
    out["cv"] = cv
    if len(have) < 3:
        out["held_out"] = {"skipped": "fewer than k = 3 training trials with a feature"}
        return out, None
    rec = ObjectRecognizer().fit(x, g, s)
    out["held_out"] = held_out_check(rec, train, held)
    return out, rec


def _key(r: Dict[str, Any]) -> str:
    return f"{r['object']} seed {r['seed']} ({r['split']})"


def held_out_check(rec: ObjectRecognizer, train: Sequence[Dict[str, Any]],
                   held: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Accuracy of the recognizer (fitted on all training trials) on the held-out grasps, and the smallest
    distance [m] between a held-out object position and any training position of the same object."""
    hx, hg, hs, hhave = features_table(held)
    rows = []
    if len(hhave):
        pg, ps = rec.predict(hx)
        rows = [{"object": r["object"], "seed": r["seed"], "geometry": str(a), "stiffness": str(b),
                 "geometry_ok": str(a) == r["category"], "stiffness_ok": str(b) == r["material"]}
                for r, a, b in zip(hhave, pg, ps)]
    g_ok = [r["geometry_ok"] for r in rows]
    s_ok = [r["stiffness_ok"] for r in rows if r["geometry_ok"]]  # second stage as in the CV
    dist: Dict[str, Optional[float]] = {}
    for r in held:
        tr = np.asarray([t["object_xy_m"] for t in train if t["object"] == r["object"]], dtype=float)
        d = None if tr.size == 0 else float(np.min(np.linalg.norm(tr - np.asarray(r["object_xy_m"]), axis=1)))
        prev = dist.get(r["object"])
        dist[r["object"]] = d if prev is None else (prev if d is None else min(prev, d))
    finite = [d for d in dist.values() if d is not None]
    return {"n": len(held), "with_feature": len(hhave), "left_out": len(held) - len(hhave),
            "geometry_accuracy": _rate(sum(g_ok), len(g_ok), TARGETS["geometry_accuracy"]),
            "stiffness_accuracy": _rate(sum(s_ok), len(s_ok), TARGETS["stiffness_accuracy"]),
            "object_accuracy": _rate(sum(r["geometry_ok"] and r["stiffness_ok"] for r in rows), len(rows)),
            "min_distance_to_training_m": min(finite) if finite else None,
            "min_distance_to_training_m_per_object": dist, "predictions": rows}


# --------------------------------------------------------------------------------------------- summary
def summarize(train: Sequence[Dict[str, Any]], held: Sequence[Dict[str, Any]], recog: Dict[str, Any],
              config: Dict[str, Any], wall_s: float, ran: int) -> Dict[str, Any]:
    """The run's summary.json content (see the module docstring for the targets)."""
    n = len(train)
    succ = [r for r in train if r["success"]]
    per = {}
    for obj in config["objects"]:
        rs = [r for r in train if r["object"] == obj]
        per[obj] = {"trials": len(rs), "success": sum(r["success"] for r in rs),
                    "success_rate": (sum(r["success"] for r in rs) / len(rs)) if rs else None,
                    "found": sum(bool(r["found"]) for r in rs), "fractures": sum(bool(r["fracture"]) for r in rs),
                    "drops": sum(bool(r["dropped"]) for r in rs),
                    "no_feature": sum(r.get("features") is None for r in rs)}
    return {
        "experiment": "blind_grasp", "config": config, "wall_s": wall_s,
        "trials": {"train": n, "held_out": len(held), "ran_this_run": ran, "from_store": n + len(held) - ran},
        "blind_grasp": {
            "success_rate": _rate(len(succ), n, TARGETS["success_rate"]),
            "found_rate": _rate(sum(bool(r["found"]) for r in train), n),
            "grasped_rate": _rate(sum(bool(r["grasped"]) for r in train), n),
            "fractures": sum(bool(r["fracture"]) for r in train),
            "drops": sum(bool(r["dropped"]) for r in train),
            "held_out_success_rate": _rate(sum(r["success"] for r in held), len(held), TARGETS["success_rate"]),
            "contact_side": {s: sum(r.get("contact_side") == s for r in train) for s in ("palmar", "dorsal")},
        },
        "timing_s": {"found": _stats([r["found_s"] for r in succ]), "grasp": _stats([r["grasp_s"] for r in succ]),
                     "over": "successful training trials"},
        "recognition": recog,
        "no_feature_trials": [_key(r) for r in list(train) + list(held) if r.get("features") is None],
        "per_object": per,
        "paper": {k: PB[k] for k in ("objects", "trials_per_object", "cv_folds", "knn_k", "geometry_accuracy",
                                     "cylinder_stiffness_accuracy_approx", "sweeps", "preload_flex_ms")},
        "trial_rows": [{k: r.get(k) for k in ("object", "split", "seed", "success", "found", "grasped", "fracture",
                                               "dropped", "found_s", "grasp_s", "contact_side", "object_xy_m",
                                               "located_xy_m")} | {"has_feature": r.get("features") is not None}
                       for r in list(train) + list(held)],
    }


# ---------------------------------------------------------------------------------------------- report
def _f(v: Any, pct: bool = True) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.1%}" if pct else f"{v:.3g}"
    return str(v)


def write_report(d: Path, s: Dict[str, Any]) -> Path:
    """``report.md``: the summary as tables (measured | target | paper) with the figures embedded."""
    c, bg, rc = s["config"], s["blind_grasp"], s["recognition"]
    cv = rc["cv"]
    L = [f"# Blind sweep-and-grasp with proprioceptive recognition ({c['scene']} scene)", "",
         f"{len(c['objects'])} objects, {c['trials']} training + {c['held_out']} held-out trials each, "
         f"{c['backend']} backend x {c['workers']}, firmware {'on (SIL)' if c['firmware'] else 'off'}; "
         f"wall time {s['wall_s']:.0f} s ({s['trials']['ran_this_run']} trials run, "
         f"{s['trials']['from_store']} from the store).", "",
         "## Grasping (training trials)", "", "| quantity | measured | target | paper |", "|---|---|---|---|",
         f"| success (found, lifted 5 cm, held 2 s, intact) | {_f(bg['success_rate']['measured'])} "
         f"({bg['success_rate']['count']}/{bg['success_rate']['of']}) | >= 95% | - |",
         f"| found | {_f(bg['found_rate']['measured'])} ({bg['found_rate']['count']}/{bg['found_rate']['of']}) "
         "| - | - |",
         f"| grasped (READY) | {_f(bg['grasped_rate']['measured'])} | - | - |",
         f"| fractures / drops | {bg['fractures']} / {bg['drops']} | 0 | - |",
         f"| held-out success | {_f(bg['held_out_success_rate']['measured'])} "
         f"({bg['held_out_success_rate']['count']}/{bg['held_out_success_rate']['of']}) | >= 95% | - |"]
    t = s["timing_s"]
    for k, verb in (("found", "find"), ("grasp", "grasp (READY)")):
        L.append(f"| time to {verb} [s], median (min-max), n = {t[k]['n']} | {_f(t[k]['median'], False)} "
                 f"({_f(t[k]['min'], False)}-{_f(t[k]['max'], False)}) | - | - |")
    L += ["", "## Recognition", "", f"{cv['folds']}-fold cross-validation on {cv['n']} training grasps "
          f"({cv['left_out']} without a feature left out); recognition failures (no feature): "
          f"{rc['recognition_failures']['count']}.", "", "| quantity | measured | target | paper |",
          "|---|---|---|---|"]
    if "geometry_accuracy" in cv:
        ga = cv["geometry_accuracy"]
        L.append(f"| geometry accuracy (CV) | {_f(ga['measured'])} | >= {ga['target']:.1%} (goal {ga['goal']:.0%}) "
                 f"| {ga['paper']:.1%} |")
        for geo, st in cv["stiffness"].items():
            L.append(f"| stiffness accuracy, {geo} (CV, n = {st['n']}) | {_f(st['measured'])} | >= 90% | "
                     f"{'~80%' if st['paper'] else 'high'} |")
    else:
        L.append(f"| cross-validation | {cv['skipped']} | - | - |")
    ho = rc["held_out"]
    if "geometry_accuracy" in ho:
        L.append(f"| held-out geometry accuracy (n = {ho['geometry_accuracy']['of']}) | "
                 f"{_f(ho['geometry_accuracy']['measured'])} | >= 95.3% | - |")
        L.append(f"| held-out stiffness accuracy (n = {ho['stiffness_accuracy']['of']}) | "
                 f"{_f(ho['stiffness_accuracy']['measured'])} | >= 90% | - |")
        md = ho["min_distance_to_training_m"]
        L += ["", f"Held-out positions: the closest one is {'-' if md is None else f'{md * 1e3:.1f} mm'} from a "
              "training position of the same object (the recognizer is fitted on all training grasps)."]
    L += ["", "## Per object", "", "| object | trials | success | found | fractures | drops | no feature |",
          "|---|---|---|---|---|---|---|"]
    L += [f"| {o} | {p['trials']} | {_f(p['success_rate'])} | {p['found']} | {p['fractures']} | {p['drops']} | "
          f"{p['no_feature']} |" for o, p in s["per_object"].items()]
    if s["no_feature_trials"]:
        L += ["", "Trials without a feature (recognition failures): " + ", ".join(s["no_feature_trials"]) + "."]
    L += ["", "## Figures", ""]
    for name, what in FIGURES.items():
        if (d / name).exists():
            L += [f"![{name}]({name})", "", f"*{what}*", ""]
    if s.get("video"):
        L += [f"Video: [{s['video']['file']}]({s['video']['file']}) ({s['video']['frames']} frames at "
              f"{s['video']['fps']:g} fps): one episode with the sweep path inset, the time and phase, and the "
              "recognition result at the end.", ""]
    path = d / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path


# --------------------------------------------------------------------------------------------- figures
def _confusion_axes(ax, m: np.ndarray, labels: Sequence[str], title: str) -> None:
    m = np.asarray(m, dtype=float)
    rows = m.sum(axis=1, keepdims=True)
    norm = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)
    ax.imshow(norm, vmin=0, vmax=1, cmap="Blues")
    for i in range(len(labels)):
        for j in range(len(labels)):
            ax.text(j, i, f"{norm[i, j]:.2f}\n({int(m[i, j])})", ha="center", va="center", fontsize=7,
                    color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(d: Path, s: Dict[str, Any], results: Sequence[Tuple[Dict[str, Any], Dict[str, np.ndarray]]]
                  ) -> List[Path]:
    """The five PNGs of :data:`FIGURES` (the confusion ones only when the CV ran). ``results``: (summary,
    arrays) of every trial, training first."""
    out: List[Path] = []
    cv = s["recognition"]["cv"]
    if "geometry_confusion" in cv:
        n = len(cv["geometry_labels"])
        fig, ax = plt.subplots(figsize=(1.6 + 0.75 * n, 1.2 + 0.7 * n))
        _confusion_axes(ax, cv["geometry_confusion"], cv["geometry_labels"],
                        f"geometry, {cv['folds']}-fold CV: {cv['geometry_accuracy']['measured']:.1%}")
        out.append(_save(fig, d / "confusion_geometry.png"))
        geos = list(cv["stiffness"])
        cols = min(4, len(geos))
        fig, axes = plt.subplots(-(-len(geos) // cols), cols, figsize=(3.2 * cols, 3.0 * -(-len(geos) // cols)),
                                 squeeze=False)
        for ax, geo in zip(axes.flat, geos):
            st = cv["stiffness"][geo]
            acc = "-" if st["measured"] is None else f"{st['measured']:.0%}"
            _confusion_axes(ax, st["confusion"], st["labels"], f"{geo}: {acc}")
        for ax in list(axes.flat)[len(geos):]:
            ax.axis("off")
        out.append(_save(fig, d / "confusion_stiffness.png"))
    ex = _examples(results)
    posed = [(r, a) for r, a in ex if r.get("q_true_deg") is not None and r.get("q_est_deg") is not None]
    fig, axes = plt.subplots(1, max(1, len(posed)), figsize=(3.6 * max(1, len(posed)), 3.4), squeeze=False)
    for ax, (r, _) in zip(axes.flat, posed):
        est, true = np.asarray(r["q_est_deg"], dtype=float), np.asarray(r["q_true_deg"], dtype=float)
        j = np.arange(len(ANGLES))
        ax.vlines(j, np.fmin(est, true), np.fmax(est, true), color="0.6", lw=1)  # the error of each joint
        ax.plot(j, true, "o", label="true")
        ax.plot(j, est, "x", ms=8, label="estimated")
        ax.set_xticks(range(len(ANGLES)), ANGLES, rotation=60, fontsize=7)
        ax.set_ylabel("joint angle [deg]")
        ax.set_title(f"{r['object']} s{r['seed']}: |err| {np.nanmean(np.abs(est - true)):.1f} deg", fontsize=8)
        ax.legend(fontsize=7)
    if not posed:
        axes[0, 0].text(0.5, 0.5, "no successful trial with a posture", ha="center")
    out.append(_save(fig, d / "posture.png"))
    fig, axes = plt.subplots(max(1, len(ex)), 1, figsize=(9, 2.4 * max(1, len(ex))), squeeze=False)
    names = ("index", "middle", "ring", "little", "thumb IP")
    for ax, (r, a) in zip(axes.flat, ex):
        tension = np.asarray(a["tension_N"], dtype=float)
        t = np.arange(len(tension)) / 1000.0  # 1 kHz samples
        for c in range(tension.shape[1]):
            ax.plot(t, tension[:, c], lw=0.8, label=names[c])
        for k, col in (("found_s", "tab:red"), ("grasp_s", "tab:green")):
            if r.get(k) is not None:
                ax.axvline(r[k], color=col, ls="--", lw=1, label="found" if k == "found_s" else "READY")
        ax.set_ylabel("tension [N]")
        ax.set_title(f"{r['object']} seed {r['seed']} ({r['split']})", fontsize=8)
        ax.legend(fontsize=6, ncol=7, loc="upper left")
    axes.flat[-1].set_xlabel("time [s]")
    out.append(_save(fig, d / "tension_traces.png"))
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    objs = sorted({r["object"] for r, _ in results})
    colours = {o: plt.cm.tab20(i % 20) for i, o in enumerate(objs)}
    for r, a in results:
        tcp = np.asarray(a["tcp_m"], dtype=float)
        col = colours[r["object"]]
        ax.plot(tcp[:, 0], tcp[:, 1], lw=0.6, alpha=0.6, color=col)
        ax.plot(*r["object_xy_m"], "o", ms=6, mfc="none", color=col)
        if r.get("located_xy_m") is not None:
            ax.plot(*r["located_xy_m"], "x", ms=6, color=col)
            ax.plot(*np.array([r["object_xy_m"], r["located_xy_m"]]).T, ":", lw=0.8, color=col)
    for o in objs:
        ax.plot([], [], color=colours[o], label=o)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("TCP paths (top view): o true, x located", fontsize=9)
    ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    out.append(_save(fig, d / "sweep_paths.png"))
    return out


def _examples(results: Sequence[Tuple[Dict[str, Any], Dict[str, np.ndarray]]]
              ) -> List[Tuple[Dict[str, Any], Dict[str, np.ndarray]]]:
    """Up to :data:`N_EXAMPLES` successful trials of different objects (any trial if none succeeded)."""
    pool = [x for x in results if x[0]["success"]] or list(results)
    seen, ex = set(), []
    for r, a in pool:
        if r["object"] not in seen:
            seen.add(r["object"])
            ex.append((r, a))
        if len(ex) == N_EXAMPLES:
            break
    return ex
