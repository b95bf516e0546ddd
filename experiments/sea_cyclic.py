"""SEA calibration and cyclic loading (paper Section IV-A, Fig. 8).

The SEA's cable is tied to a simulated load cell and loaded 0 -> 45 N -> 0 (90 % of the maximum), cycle
after cycle. The sensor chain is the device's: true tension -> sliding block (friction, progressive
springs that relax with wear) -> potentiometer wiper (misalignment bow that grows with wear) -> ADS1015
codes (0.5 LSB noise) -> eq. (3). Slope and intercept of eq. (3) are fitted by least squares on the
loading halves of the first 100 cycles, then every cycle's loading half is compared with the load cell:
mean and peak absolute error per cycle (Fig. 8(c)); the first and last two cycles are plotted over
time (Fig. 8(b)). An ablation runs each error source alone.

Evaluated at the sensor level with numpy (no PyBullet), so the paper's 50,000 cycles run in seconds.

    python -m experiments.sea_cyclic [--quick] [--out DIR]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from envs.actuator import SeaCalibration  # noqa: E402
from envs.sea_errors import SeaErrorModel, adc_codes, wiper_position  # noqa: E402
from hand_urdf.params import DEFAULT_HAND, HandParams  # noqa: E402

from ._common import PAPER, out_dir, parse_args, write_summary  # noqa: E402

NAME = "sea_cyclic"
PEAK_TENSION = 45.0  # N, paper: ~90 % of the 49 N maximum
SAMPLES_PER_HALF = 100  # samples on the way up (and as many on the way down)
CALIBRATION_CYCLES = 100
LOAD_CELL_NOISE = 0.02  # N rms of the reference load cell (333FDX class)


def loading_half() -> np.ndarray:
    return np.linspace(0.0, PEAK_TENSION, SAMPLES_PER_HALF)


def simulate_codes(cycles: np.ndarray, hand: HandParams, errors: SeaErrorModel, rng: np.random.Generator,
                   with_unloading: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """ADC codes and load-cell readings for the given cycle indices: arrays (n_cycles, samples)."""
    up = loading_half()
    tension = np.concatenate([up, up[::-1]]) if with_unloading else up
    direction = np.concatenate([np.ones_like(up), -np.ones_like(up)]) if with_unloading else np.ones_like(up)
    t = np.broadcast_to(tension, (cycles.size, tension.size))
    d = np.broadcast_to(direction, t.shape)
    c = np.broadcast_to(cycles[:, None], t.shape)
    codes = adc_codes(wiper_position(t, d, c, hand.sea, hand.sensor, errors), hand.sensor, rng)
    load_cell = t + rng.standard_normal(t.shape) * LOAD_CELL_NOISE
    return codes, load_cell


def run_cycles(total: int, hand: HandParams, errors: SeaErrorModel, seed: int, progress: bool = True,
               chunk: int = 5000) -> Dict[str, Any]:
    rng = np.random.default_rng(seed)
    cal_codes, cal_lc = simulate_codes(np.arange(CALIBRATION_CYCLES), hand, errors, rng)
    calibration = SeaCalibration.fit(cal_codes.ravel(), cal_lc.ravel())
    mean_err = np.empty(total)
    peak_err = np.empty(total)
    starts = range(0, total, chunk)
    for s in tqdm(starts, desc="cycles", unit="chunk", disable=not progress):
        cyc = np.arange(s, min(s + chunk, total))
        codes, lc = simulate_codes(cyc, hand, errors, rng)
        err = np.abs(calibration.tension(codes) - lc)
        mean_err[cyc] = err.mean(axis=1)
        peak_err[cyc] = err.max(axis=1)
    return {"calibration": calibration, "mean_error": mean_err, "peak_error": peak_err}


def _stats(res: Dict[str, Any]) -> Dict[str, float]:
    m, p = res["mean_error"], res["peak_error"]
    return {"mean_error_over_test_N": float(m.mean()), "max_mean_error_N": float(m.max()),
            "peak_error_over_test_N": float(p.max()), "first_two_cycles_peak_error_N": float(p[:2].max()),
            "last_two_cycles_peak_error_N": float(p[-2:].max())}


def plot(res: Dict[str, Any], total: int, hand: HandParams, errors: SeaErrorModel, path: Path) -> None:
    rng = np.random.default_rng(123)
    cal = res["calibration"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, cycles, title in ((axes[0], np.array([0, 1]), "first two cycles"),
                              (axes[1], np.array([total - 2, total - 1]), "last two cycles")):
        codes, lc = simulate_codes(cycles, hand, errors, rng, with_unloading=True)
        t = np.arange(codes.size) / (2 * SAMPLES_PER_HALF)  # time in cycles
        ax.plot(t, lc.ravel(), color="k", lw=1.2, label="load cell")
        ax.plot(t, cal.tension(codes.ravel()), color="tab:red", lw=0.9, label="MPC-SEA")
        ax.set_title(title)
        ax.set_xlabel("time [cycles]")
        ax.set_ylabel("tension [N]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    n = np.arange(1, total + 1)
    axes[2].plot(n, res["peak_error"], color="tab:orange", lw=0.5, label="peak error")
    axes[2].plot(n, res["mean_error"], color="tab:blue", lw=0.5, label="mean error")
    axes[2].axhline(PAPER["sea_cyclic_test"]["peak_error_below_N"], color="tab:orange", ls="--", lw=0.8)
    axes[2].axhline(PAPER["sea_cyclic_test"]["mean_error_below_N"], color="tab:blue", ls="--", lw=0.8)
    axes[2].set_xlabel("cycle")
    axes[2].set_ylabel("error [N]")
    axes[2].set_title("error per cycle (loading), paper bounds dashed")
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    fig.suptitle("MPC-SEA cyclic loading 0-45 N (cf. paper Fig. 8)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "SEA calibration and cyclic loading study")
    directory = out_dir(args.out, NAME)
    total = 2000 if args.quick else int(PAPER["sea_cyclic_test"]["cycles"])
    hand = DEFAULT_HAND
    errors = SeaErrorModel()
    res = run_cycles(total, hand, errors, seed=0)
    stats = _stats(res)
    ablation = {}
    for source in ("friction", "nonlinearity", "misalignment", "adc_noise_only"):
        model = errors.scaled(**({} if source == "adc_noise_only" else {source: True}))
        ablation[source] = _stats(run_cycles(total, hand, model, seed=1, progress=False))
    paper = PAPER["sea_cyclic_test"]
    summary = {
        "experiment": NAME, "quick": args.quick, "cycles": total, "calibration_cycles": CALIBRATION_CYCLES,
        "calibration": {"slope_N_per_code": res["calibration"].slope, "intercept_N": res["calibration"].intercept,
                        "nominal_slope_N_per_code": SeaCalibration.nominal(hand.sea, hand.sensor).slope,
                        "nominal_intercept_N": SeaCalibration.nominal(hand.sea, hand.sensor).intercept},
        "error_model": errors.__dict__, "load_cell_noise_N": LOAD_CELL_NOISE,
        **stats, "ablation_each_source_alone": ablation,
        "paper": {"mean_error_below_N": paper["mean_error_below_N"], "peak_error_below_N": paper["peak_error_below_N"],
                  "first_cycles_error_below_N": paper["first_cycles_error_below_N"],
                  "last_cycles_peak_error_N": paper["last_cycles_peak_error_N"], "cycles": paper["cycles"]},
        "checks": {"mean_error_below_1N": stats["max_mean_error_N"] < paper["mean_error_below_N"],
                   "peak_error_below_2N": stats["peak_error_over_test_N"] < paper["peak_error_below_N"],
                   "first_cycles_below_0_9N": stats["first_two_cycles_peak_error_N"] < paper["first_cycles_error_below_N"]},
    }
    write_summary(directory, summary)
    plot(res, total, hand, errors, directory / "sea_cyclic.png")
    lines = ["# MPC-SEA calibration and cyclic loading", "",
             f"{total} cycles 0 -> {PEAK_TENSION:.0f} N -> 0; eq. (3) fitted on the first {CALIBRATION_CYCLES} "
             f"cycles: slope {res['calibration'].slope:.5f} N/code, intercept {res['calibration'].intercept:.3f} N "
             f"(nominal {summary['calibration']['nominal_slope_N_per_code']:.5f}, "
             f"{summary['calibration']['nominal_intercept_N']:.3f}).", "",
             "| figure | ours | paper |", "|---|---|---|",
             f"| largest per-cycle mean error [N] | {stats['max_mean_error_N']:.3f} | < {paper['mean_error_below_N']} |",
             f"| mean error over the test [N] | {stats['mean_error_over_test_N']:.3f} | |",
             f"| peak error over the test [N] | {stats['peak_error_over_test_N']:.3f} | < {paper['peak_error_below_N']} |",
             f"| peak error, first two cycles [N] | {stats['first_two_cycles_peak_error_N']:.3f} | < {paper['first_cycles_error_below_N']} |",
             f"| peak error, last two cycles [N] | {stats['last_two_cycles_peak_error_N']:.3f} | ~ {paper['last_cycles_peak_error_N']} |",
             "", "Each error source alone (with ADC noise):", "",
             "| source | mean over test [N] | peak over test [N] | last-cycle peak [N] |", "|---|---|---|---|"]
    for source, s in ablation.items():
        lines.append(f"| {source} | {s['mean_error_over_test_N']:.3f} | {s['peak_error_over_test_N']:.3f} | "
                     f"{s['last_two_cycles_peak_error_N']:.3f} |")
    lines += ["", "Friction shifts the loading branch by a constant that the calibration absorbs until wear grows it; "
              "the springs' relaxation and set at high compression make the reading high at high tension, the "
              "error that grows over the test; the misalignment bow is largest at mid travel. On unloading "
              "(plotted, not scored, as in the paper) friction reverses and adds to the error.", "", "![cyclic loading](sea_cyclic.png)", ""]
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines[:12]))
    return summary


if __name__ == "__main__":
    main()
