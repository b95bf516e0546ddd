"""Speed of the simulator and of the firmware core (issue 12 item 7; issue 9 item 9 for HandGrasp's
breakdown), every figure beside its target, in ``summary.json`` and ``report.md``:

1. **Per env** (:mod:`experiments._bench_envs`): physics steps/s and real-time factor for FingerBench,
   FingerGrasp, HandGrasp and BlindGrasp (scripted scenes, :mod:`experiments._bench_drivers`); the tendon
   layer as a ratio to bare stepping of the same scene, both timed per call in the same ticks of one loop
   (ratio per repeat; min and median); env steps/s at each env's default control rate.
2. **SubprocVecEnv** (:mod:`experiments._bench_vec`): 1 against 2 spawned workers on the 2 cores, the
   module-prefixed id, wall time, with the machine's load and busiest processes.
3. **Profile solve** (:mod:`experiments._bench_solve`): the quasi-static reference profile (eqs. (4)-(12),
   SLSQP per 0.05 mm of excursion), uncached, against its 2 s target; the PIP inverse's fit and one call.
4. **Firmware** (:mod:`experiments._bench_firmware`): x86-64 instructions per tick (callgrind, as
   :mod:`experiments.firmware_cost`) for one finger and five fingers in FREE_FLEXION, LOADING and HOLD.
5. **Hot path** (:mod:`experiments._bench_hotpath`): py-spy (else pyinstrument) profiles of FingerGrasp's and
   HandGrasp's ``env.step``; the soft contact's before/after (the legacy copy, :mod:`experiments._bench_legacy`, against
   the current code in one run, with the observations' bit-identity); the arm joint read's cost.
6. **HandGrasp breakdown and engine settings** (:mod:`experiments._bench_hand`, issue 9 item 9).

Times are thread CPU time except the vector-env section (wall); the machine is shared (2 cores), so the
load average at the start and the end is recorded. A benchmark, not a timed test: ratios are measured
within one run so that machine noise largely cancels.

    python -m experiments.bench [--quick] [--out DIR]
"""

from __future__ import annotations

import platform
import time
from typing import Any, Dict, List

from . import _bench_envs, _bench_firmware, _bench_hand, _bench_hotpath, _bench_solve, _bench_vec
from ._bench_hand import HAND_GOALS, HAND_OBJECTS, hand_grasp_report, measure_hand_grasp, measure_settings
from ._bench_run import machine_load, timer_cost
from ._common import out_dir, parse_args, write_summary

NAME = "bench"
SCENE_ORDER = ("FingerBench", "FingerGrasp", "HandGrasp", "BlindGrasp")
# targets: FingerBench (foundation issue) >= 20x real time, layer <= 2.5x bare; HandGrasp (issue 9) >= 10x,
# layer <= 1.15x bare, bare <= 87 us/tick; the profile solve <= 2 s; the firmware <= 5000 instructions/tick
GOALS = {"FingerBench": {"real_time_factor_min": 20.0, "layer_vs_bare_max": 2.5},
         "HandGrasp": {"real_time_factor_min": HAND_GOALS["real_time_factor_min"],
                       "layer_vs_bare_max": HAND_GOALS["layer_vs_bare_max"],
                       "bare_us_per_tick_max": HAND_GOALS["bare_us_per_tick_max"]},
         "profile_solve_s_max": _bench_solve.SOLVE_TARGET_S, "firmware_instructions_per_tick_max": 5000}
VEC_ENVS = ("envs:TendonHand/FingerGrasp-v0", "envs:TendonHand/HandGrasp-v0")


def _sizes(quick: bool) -> Dict[str, Any]:
    """Run lengths: ``--quick`` (the test suite's) or full."""
    if quick:
        return {"scene_ticks": 300, "scene_repeats": 2, "compare_ticks": {"FingerGrasp": 600, "HandGrasp": 1800}, "compare_repeats": 2,
                "profile_ticks": {"FingerGrasp": 1000}, "vec_envs": VEC_ENVS[:1], "vec_steps": 20,
                "vec_repeats": 1, "solve_repeats": 1, "solve_x_max": 4.0e-3, "hand_ticks": 300, "hand_repeats": 2,
                "settings_seeds": (0,), "settings_ticks": 300}
    return {"scene_ticks": 6000, "scene_repeats": 5, "compare_ticks": {"FingerGrasp": 6000, "HandGrasp": 5000}, "compare_repeats": 5,
            "profile_ticks": {"FingerGrasp": 8000, "HandGrasp": 5000}, "vec_envs": VEC_ENVS, "vec_steps": 300,
            "vec_repeats": 3, "solve_repeats": 3, "solve_x_max": 40.0e-3, "hand_ticks": 3000, "hand_repeats": 5,
            "settings_seeds": (0, 1, 2, 3), "settings_ticks": 2500}


def checks(summary: Dict[str, Any]) -> Dict[str, bool]:
    """Each figure against its target (True = met)."""
    e, g = summary["envs"], GOALS
    fb, hg = e["FingerBench"], e["HandGrasp"]
    return {"fingerbench_real_time_20x": fb["real_time_factor"]["min"] >= g["FingerBench"]["real_time_factor_min"],
            "fingerbench_layer_2_5x": fb["layer_vs_bare"]["median"] <= g["FingerBench"]["layer_vs_bare_max"],
            "handgrasp_real_time_10x": hg["real_time_factor"]["min"] >= g["HandGrasp"]["real_time_factor_min"],
            "handgrasp_layer_1_15x": hg["layer_vs_bare"]["median"] <= g["HandGrasp"]["layer_vs_bare_max"],
            "handgrasp_bare_87us": hg["us_per_tick"]["step"]["median"] <= g["HandGrasp"]["bare_us_per_tick_max"],
            "profile_solve_2s": summary["profile_solve"]["finger_profile_s"]["median"] <= g["profile_solve_s_max"],
            "firmware_5000_instructions": max(v["instructions_per_tick"] for k, v in summary["firmware"]["five_fingers"].items())
            <= g["firmware_instructions_per_tick_max"]}


def hot_path_report(h: Dict[str, Any]) -> List[str]:
    lines = ["# Hot path (env.step only)", ""]
    for p in h["profiles"]:
        size = f"{p['step_samples']} samples" if "step_samples" in p else f"{p['step_s'] * 1e3:.0f} ms"
        lines += [f"## {p['scene']} ({p['ticks']} ticks, {p['profiler']}, {size})", "", "Inclusive share of env.step: " +
                  ", ".join(f"{k} {v:.1f} %" for k, v in sorted(p["parts_percent"].items(), key=lambda kv: -kv[1])),
                  "", "Most self time: " + ", ".join(f"{k} {v:.1f} %" for k, v in p["top_self_percent"]), ""]
    lines += ["## Soft contact before / after (one run, alternating, same seeds)", "",
              "| scene | legacy us/tick (median) | current | legacy / current (min / median) | bit-identical |",
              "|---|---|---|---|---|"]
    for c in h["soft_contact_before_after"]:
        u, r = c["us_per_tick"], c["legacy_over_current"]
        lines.append(f"| {c['scene']} | {u['legacy']['median']:.1f} | {u['current']['median']:.1f} | "
                     f"{r['min']:.3f} / {r['median']:.3f} | {c['bit_identical']} |")
    lines += ["", f"Arm joint read (`Arm.joint_angles`, twice per TendonHandEnv step): {h['arm_joint_read_us']:.1f} us "
                  "per call.", ""]
    return lines


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "simulator and firmware speed figures beside their targets")
    directory = out_dir(args.out, NAME)
    n = _sizes(args.quick)
    load_start = machine_load()
    summary: Dict[str, Any] = {"experiment": NAME, "quick": args.quick, "sizes": {k: list(v) if isinstance(v, tuple) else v
                                                                       for k, v in n.items()},
                               "machine": {"python": platform.python_version(),
                                           "processor": platform.processor() or platform.machine(),
                                           "load_at_start": load_start},
                               "goals": GOALS, "timer_us_per_call": timer_cost()}
    took: Dict[str, float] = {}
    t0 = time.perf_counter()
    summary["envs"] = {s: _bench_envs.measure_scene(s, n["scene_ticks"], n["scene_repeats"]) for s in SCENE_ORDER}
    took["envs"], t0 = time.perf_counter() - t0, time.perf_counter()
    summary["hot_path"] = {
        "profiles": [_bench_hotpath.profile(s, t) for s, t in n["profile_ticks"].items()],
        "soft_contact_before_after": [_bench_hotpath.compare_soft_contact(s, t, n["compare_repeats"])
                                      for s, t in n["compare_ticks"].items()],
        "arm_joint_read_us": _bench_hotpath.arm_joint_read_us()}
    took["hot_path"], t0 = time.perf_counter() - t0, time.perf_counter()
    summary["profile_solve"] = _bench_solve.measure_solve(n["solve_repeats"], x_max=n["solve_x_max"],
                                                          thumb_x_max=min(n["solve_x_max"], 32.0e-3))
    took["profile_solve"], t0 = time.perf_counter() - t0, time.perf_counter()
    summary["firmware"] = _bench_firmware.measure_firmware()
    took["firmware"], t0 = time.perf_counter() - t0, time.perf_counter()
    summary["vec_env"] = [_bench_vec.measure_scaling(e, n["vec_steps"], n["vec_repeats"]) for e in n["vec_envs"]]
    took["vec_env"], t0 = time.perf_counter() - t0, time.perf_counter()
    summary["hand_grasp"] = {"ticks": n["hand_ticks"], "repeats": n["hand_repeats"], "control_hz": 50,
                             "objects": [measure_hand_grasp(o, n["hand_ticks"], n["hand_repeats"]) for o in HAND_OBJECTS],
                             "goals": HAND_GOALS}
    summary["hand_grasp"]["engine_settings"] = [measure_settings(o, n["settings_seeds"], n["settings_ticks"])
                                                for o in HAND_OBJECTS]
    took["hand_grasp"] = time.perf_counter() - t0
    summary["section_wall_s"] = took  # what each section took (wall), the run's own cost
    summary["machine"]["load_at_end"] = machine_load()
    summary["checks"] = checks(summary)
    write_summary(directory, summary)
    g = GOALS
    lines = [f"Load average at start {load_start['load_average']}, at end {summary['machine']['load_at_end']['load_average']} "
             f"({load_start['cpus']} cores; busiest at start: {', '.join(load_start['busiest'])}).", "",
             f"Targets: FingerBench >= {g['FingerBench']['real_time_factor_min']:g}x real time, layer <= "
             f"{g['FingerBench']['layer_vs_bare_max']:g}x bare; HandGrasp >= {g['HandGrasp']['real_time_factor_min']:g}x, "
             f"layer <= {g['HandGrasp']['layer_vs_bare_max']:g}x, bare <= {g['HandGrasp']['bare_us_per_tick_max']:g} us/tick; "
             f"profile solve <= {g['profile_solve_s_max']:g} s; firmware <= {g['firmware_instructions_per_tick_max']} "
             "instructions per tick (hand).", "",
             "Checks: " + ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in summary["checks"].items()), ""]
    lines += _bench_envs.report([summary["envs"][s] for s in SCENE_ORDER], summary["timer_us_per_call"])
    lines += hot_path_report(summary["hot_path"])
    lines += _bench_solve.report(summary["profile_solve"]) + _bench_firmware.report(summary["firmware"])
    lines += _bench_vec.report(summary["vec_env"])
    lines += hand_grasp_report(summary["hand_grasp"]) + _bench_hand.settings_report(summary["hand_grasp"]["engine_settings"])
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
