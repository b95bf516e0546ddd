"""Long runs (issue 12 item 6): every env of ``envs.ENV_IDS`` for >= 10^6 physics ticks (1 ms) with random
actions and again with its rule-based controller, then create/reset/close cycles.

    python -m experiments.soak [--quick] [--out DIR] [--envs ID ...] [--steps N] [--cycles N] [--workers N]
    python -m experiments.soak --report-only --out DIR   # a running or interrupted soak's figures so far

Per env, in its own worker process (at most 2, ``nice``), so that the resident memory is the env's own
(:mod:`experiments._soak_worker`): the checks after every env step (no NaN/inf in the observation, the reward
or ``info``'s true state; the observation inside its space; no tendon-joint rate above ``3 v0 / r_min``, the
motor's no-load tendon speed through the smallest moment arm of eq. (9) with a margin; no arm joint above its
URDF velocity limit + 1 %, both at every physics tick of the step; every body inside the scene box:
:mod:`experiments._soak_bounds`), the RSS growth
after warm-up (target <= 5 %), then ``--cycles`` (500) make/reset/close cycles: PyBullet connections left
open (target 0) and RSS growth over them (target <= 5 %).

``--quick`` (the test's): the correctness parts only: ``--steps`` 2000 ticks per mode and 20 cycles by
default, no memory verdict (memory is the soak's figure, not a test's).

Writes ``summary.json`` and ``report.md`` in ``--out`` (default ``out/soak``; rewritten as each env
finishes); a running env checkpoints its figures so far to ``partial/<env>.json`` at every RSS sample (2 % of
its ticks), so an interrupted soak leaves them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from ._soak_drivers import is_hand_env
from ._soak_worker import KINDS

FULL_TICKS = 1_000_000  # per mode (issue 12: >= 10^6 physics steps)
FULL_CYCLES = 500
QUICK_TICKS = 2_000
QUICK_CYCLES = 20
RSS_TARGET = 0.05  # growth after warm-up
NICE = 10

_queue: Any = None  # the worker's progress queue (set by its initializer)


def _init_worker(queue: Any, quiet: bool) -> None:
    """A soak worker: lower priority, progress to the parent, and PyBullet's C-level prints silenced."""
    global _queue
    _queue = queue
    os.nice(NICE)
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # a shared 2-core machine
    if quiet:  # Bullet's b3Warning lines go to fd 1/2 from C: they would break the parent's progress bar
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)


def _run_one(env_id: str, ticks: int, cycles: int, seed: int, out: Path) -> Dict[str, Any]:
    """Soak then cycle one env (in a worker). Torch is not imported (it would add ~170 MiB to the env's RSS);
    should a controller import it, it runs on one thread (``OMP_NUM_THREADS`` set by the initializer)."""
    from ._soak_worker import cycle_env, soak_env

    def progress(name: str, n: int) -> None:
        if _queue is not None:
            _queue.put(n)

    partial = out / "partial" / f"{env_id.replace('/', '_')}.json"
    partial.parent.mkdir(parents=True, exist_ok=True)

    def checkpoint(result: Dict[str, Any]) -> None:
        partial.write_text(json.dumps(result, indent=1))

    result = soak_env(env_id, ticks, seed=seed, progress=progress, checkpoint=checkpoint)
    result["cycles"] = cycle_env(env_id, cycles, seed=seed)
    partial.unlink()
    return result


def verdict(r: Dict[str, Any], quick: bool) -> Dict[str, bool]:
    """Pass/fail of one env's result: correctness always, memory only in a full soak."""
    v = {"correct": sum(r["violations"].values()) == 0 and r["cycles"]["open_connections"] == 0}
    if not quick:
        v["memory"] = r["rss_growth"] <= RSS_TARGET and r["cycles"]["rss_growth"] <= RSS_TARGET
    return v


def report_md(results: List[Dict[str, Any]], quick: bool, wall: float, pending: Sequence[str]) -> str:
    """The markdown report: one row per env, then the violations' first examples."""
    lines = [f"# Soak ({'quick' if quick else 'full'})", "",
             f"{len(results)} envs done in {wall:.0f} s wall" + (f"; not finished: {', '.join(pending)}" if pending
                                                                else "") + ".", "",
             "| env | ticks random / rule | episodes | wall s | ticks/s | violations | peak tendon rate / bound "
             "rad/s | peak arm rate rad/s | RSS start / warm-up / end MiB | RSS growth | cycles | open conn. | "
             "cycle RSS growth |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        k, e, rss = r["ticks"], r["episodes"], r["rss_kib"]
        # a checkpoint of a run still going has no cycles yet
        c = r.get("cycles") or {"cycles": "-", "open_connections": "-", "rss_growth": float("nan")}
        viol = sum(r["violations"].values())
        viol_s = "0" if viol == 0 else ", ".join(f"{n} {v}" for n, v in r["violations"].items() if v)
        lines.append(
            f"| {r['env']}{' (partial)' if r.get('partial') else ''} | {k['random']} / {k['rule']} | {e['random']} / {e['rule']} | {r['wall_s']:.0f} | "
            f"{r['ticks_per_s']:.0f} | {viol_s} | {r['peak_rates']['tendon_speed']:.2f} / "
            f"{r['bounds']['tendon_speed']:.2f} | {r['peak_rates']['arm_speed']:.2f} | "
            f"{rss['start'] / 1024:.0f} / {rss['warmup'] / 1024:.0f} / {rss['end'] / 1024:.0f} | "
            f"{100 * r['rss_growth']:+.2f} % | {c['cycles']} | {c['open_connections']} | "
            f"{100 * c['rss_growth']:+.2f} % |")
    examples = [(r["env"], m) for r in results for kind in KINDS for m in r["examples"][kind]]
    if examples:
        lines += ["", "## First violations", ""] + [f"* {env}: {m}" for env, m in examples]
    if not quick:
        lines += ["", f"Memory target: RSS growth after warm-up <= {100 * RSS_TARGET:.0f} % (run and cycles)."]
    return "\n".join(lines) + "\n"


def _write(out: Path, results: List[Dict[str, Any]], args: argparse.Namespace, wall: float,
           pending: Sequence[str]) -> None:
    results = sorted(results, key=lambda r: r["env"])
    summary = {"quick": args.quick, "ticks_per_mode": args.steps, "cycles": args.cycles, "wall_s": wall,
               "pending": list(pending),
               "envs": {r["env"]: dict(r, verdict=verdict(r, args.quick)) for r in results}}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "report.md").write_text(report_md(results, args.quick, wall, pending))


def partial_report(out: Path) -> str:
    """The report of a soak in ``out`` so far: its finished envs (``summary.json``) and the checkpoints of the
    envs still running or interrupted (``partial/*.json``)."""
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {"envs": {}}
    results = list(summary["envs"].values())
    results += [json.loads(f.read_text()) for f in sorted((out / "partial").glob("*.json"))]
    pending = [r["env"] for r in results if r.get("partial")]
    return report_md(sorted(results, key=lambda r: r["env"]), bool(summary.get("quick", False)),
                     float(summary.get("wall_s", max((r["wall_s"] for r in results), default=0.0))), pending)


def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """Run the soak; returns the summary (also written to ``--out``)."""
    import envs

    p = argparse.ArgumentParser(prog="python -m experiments.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="correctness only: few ticks, 20 cycles, no memory verdict")
    p.add_argument("--out", type=Path, default=Path("out/soak"))
    p.add_argument("--envs", nargs="+", default=list(envs.ENV_IDS), choices=list(envs.ENV_IDS), metavar="ID")
    p.add_argument("--steps", type=int, default=None, help="physics ticks per mode per env")
    p.add_argument("--cycles", type=int, default=None, help="make/reset/close cycles per env")
    p.add_argument("--workers", type=int, default=2, choices=(1, 2))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--report-only", action="store_true",
                   help="print the report of the soak in --out so far (finished envs and checkpoints); run nothing")
    args = p.parse_args(argv)
    if args.report_only:
        print(partial_report(args.out))
        return {}
    args.steps = args.steps or (QUICK_TICKS if args.quick else FULL_TICKS)
    args.cycles = args.cycles or (QUICK_CYCLES if args.quick else FULL_CYCLES)
    ctx = get_context("spawn")  # a fresh interpreter per worker: its RSS is the env's alone
    queue = ctx.Manager().Queue()
    from tqdm import tqdm

    bar = tqdm(total=2 * args.steps * len(args.envs), unit="tick", unit_scale=True, file=sys.stderr,
               disable=not sys.stderr.isatty())
    results: List[Dict[str, Any]] = []
    t0 = time.perf_counter()
    pending = list(args.envs)
    with ProcessPoolExecutor(max_workers=min(args.workers, len(args.envs)), mp_context=ctx,
                             initializer=_init_worker, initargs=(queue, True), max_tasks_per_child=1) as pool:
        # max_tasks_per_child=1: a fresh process per env, so one env's memory never shows in another's RSS
        # the hand envs first: the slowest per tick, so the two workers finish close together
        order = sorted(args.envs, key=lambda e: not is_hand_env(e))
        futures = {pool.submit(_run_one, e, args.steps, args.cycles, args.seed, args.out): e for e in order}
        remaining = set(futures)
        total, ticks_done, logged = 2 * args.steps * len(args.envs), 0, 0
        while remaining:
            while not queue.empty():
                n = queue.get()
                bar.update(n)
                ticks_done += n
            if bar.disable and ticks_done >= logged + 0.05 * total:
                # without a terminal (a background run's log file): a progress line every 5 %
                logged = ticks_done
                print(f"soak: {ticks_done}/{total} ticks ({100 * ticks_done / total:.0f} %), "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
            finished = [f for f in remaining if f.done()]
            for f in finished:
                remaining.discard(f)
                results.append(f.result())
                pending.remove(futures[f])
                _write(args.out, results, args, time.perf_counter() - t0, pending)
            time.sleep(0.2)
    while not queue.empty():
        bar.update(queue.get())
    bar.close()
    wall = time.perf_counter() - t0
    _write(args.out, results, args, wall, [])
    print(report_md(sorted(results, key=lambda r: r["env"]), args.quick, wall, []))
    return json.loads((args.out / "summary.json").read_text())


if __name__ == "__main__":
    main()
