"""Cost of the firmware port: instructions per 1 kHz tick for the whole hand, RAM and flash.

* Instructions: the host build of the core (x86-64, gcc -O2, the parity flags) driven by the trace driver
  under ``valgrind --tool=callgrind``, counting only inside ``psf_hand_step`` (five PSF channels, the
  coordinator and the CMC loop). Instruction counts are repeatable where timings are not; they are
  x86-64 instructions, a proxy for the Cortex-M7 (which executes the same float32 operations, one
  instruction each with the FPv5 unit). Two workloads: a Table III grasp trace replayed on all five
  channels (staggered), and the heaviest steady phase, all five fingers in free flexion past the blank
  excursion computing the 50-sample RMSE every tick.
* Memory: ``arm-none-eabi-size`` of the Cortex-M7 target build (``make -C firmware_port target``): RAM =
  data + bss (the hand's state is a static of board/main.c), flash = text + data (the tables are const);
  plus the per-function stack from ``-fstack-usage``.

Goals: <= 5,000 instructions per tick for the whole hand, RAM <= 8 KiB.

    python -m experiments.firmware_cost [--quick] [--out DIR]
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Dict

import numpy as np

from firmware_port.trace_io import Trace, write_binary
from policies.reference_tables import build_tables
from policies.state_machine import Command, Thresholds

from ._common import out_dir, parse_args, write_summary

NAME = "firmware_cost"
FW = Path(__file__).resolve().parents[1] / "firmware_port"
GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "golden"
GOAL_INSTR = 5000
GOAL_RAM = 8 * 1024


def _make(target: str, build: Path) -> str:
    r = subprocess.run(["make", "-s", "-C", str(FW), target, f"BUILD={build}"], capture_output=True, text=True,
                       timeout=300)
    if r.returncode != 0:
        raise RuntimeError(f"make {target} failed:\n{r.stdout}\n{r.stderr}")
    return r.stdout


def steady_free_flexion(ticks: int) -> Trace:
    """All fingers in free flexion past the blank excursion, on the reference: RMSE every tick, no contact."""
    tab = build_tables()
    cal, mpc = (0.066, -1.0), 4.5e-6
    counts = (np.arange(ticks) * 0.5).astype(np.int64) + 700  # 3.2 mm on, 2.25 um/tick
    x = counts * mpc
    t = np.interp(x, np.arange(tab.t_free.values.size) * float(tab.t_free.dx), tab.t_free.values)
    codes = np.round((t - cal[1]) / cal[0]).astype(np.int64)
    commands = np.zeros(ticks, dtype=np.int64)
    commands[0] = int(Command.START)
    return Trace(codes, counts, np.arange(ticks), commands, np.zeros(ticks, dtype=bool), cal, mpc, Thresholds(),
                 name="steady_free_flexion")


def callgrind_per_tick(driver: Path, trace: Trace, work: Path, hand: bool = True) -> Dict[str, Any]:
    """Instructions inside ``psf_hand_step`` (the trace on all five channels) or, ``hand=False``, inside
    ``psf_finger_step`` (one channel), over the whole trace."""
    binf = work / f"{trace.name}.bin"
    write_binary(trace, binf, hand=hand)
    outf = work / f"callgrind.{trace.name}.out"
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={'psf_hand_step' if hand else 'psf_finger_step'}",
                        f"--callgrind-out-file={outf}", str(driver), str(binf)], capture_output=True, text=True,
                       timeout=600)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    m = re.search(r"^(?:summary|totals):\s+(\d+)", outf.read_text(), re.M)
    total = int(m.group(1))
    states = [int(s) for s in re.findall(r"^S \d+ (\d+)$", r.stdout, re.M)]
    return {"trace": trace.name, "ticks": int(trace.codes.size), "instructions": total,
            "instructions_per_tick": total / trace.codes.size, "final_states": states}


def target_sizes(build: Path) -> Dict[str, Any]:
    out = _make("target", build)
    rows = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) == 6 and p[0].isdigit():
            rows[Path(p[5]).name] = {"text": int(p[0]), "data": int(p[1]), "bss": int(p[2])}
    fw = rows["firmware.o"]
    stack = {}
    for su in sorted((build / "target").glob("*.su")):
        for line in su.read_text().splitlines():
            fn, size, kind = line.rsplit("\t", 2)
            stack[fn.split(":")[-1]] = int(size)
    return {"objects": rows, "text": fw["text"], "data": fw["data"], "bss": fw["bss"],
            "ram_bytes": fw["data"] + fw["bss"], "flash_bytes": fw["text"] + fw["data"],
            "stack_per_function": stack, "stack_upper_bound_bytes": int(sum(stack.values())),
            "undefined_check": next((ln for ln in out.splitlines() if ln.startswith("undefined symbols")), "")}


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "instructions per tick, RAM and flash of the firmware port")
    directory = out_dir(args.out, NAME)
    for tool in ("valgrind", "arm-none-eabi-gcc", "make"):
        if shutil.which(tool) is None:
            raise SystemExit(f"{tool} is missing (scripts/test.sh installs valgrind and gcc-arm-none-eabi)")
    ticks = 600 if args.quick else 3000
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        _make("host", work)
        driver = work / "host" / "psf_trace"
        grasp = Trace.load(GOLDEN / "table3_adaptive_soft3.npz")
        if args.quick:
            grasp = Trace(grasp.codes[:ticks * 2], grasp.counts[:ticks * 2], grasp.ticks[:ticks * 2],
                          grasp.commands[:ticks * 2], grasp.pause[:ticks * 2], grasp.calibration,
                          grasp.metres_per_count, grasp.thresholds, grasp.preload, grasp.name)
        runs = [callgrind_per_tick(driver, grasp, work), callgrind_per_tick(driver, steady_free_flexion(ticks), work)]
        mem = target_sizes(work)
    worst = max(r["instructions_per_tick"] for r in runs)
    summary = {"experiment": NAME, "quick": args.quick, "instruction_runs": runs,
               "instructions_per_tick_worst_workload": worst, "target": mem,
               "goals": {"instructions_per_tick_max": GOAL_INSTR, "ram_bytes_max": GOAL_RAM},
               "checks": {"instructions_per_tick_within_goal": worst <= GOAL_INSTR,
                          "ram_within_goal": mem["ram_bytes"] <= GOAL_RAM},
               "notes": "x86-64 instructions of the -O2 host build inside psf_hand_step (callgrind); sizes of the "
                        "Cortex-M7 -Os build (arm-none-eabi-size of the relocatable core + board main)"}
    write_summary(directory, summary)
    lines = ["# Firmware port cost", "",
             "| figure | measured | goal |", "|---|---|---|"]
    for r in runs:
        lines.append(f"| instructions / tick, whole hand, {r['trace']} ({r['ticks']} ticks) | "
                     f"{r['instructions_per_tick']:.0f} | <= {GOAL_INSTR} |")
    lines += [f"| RAM (data + bss) | {mem['ram_bytes']} B | <= {GOAL_RAM} B |",
              f"| flash (text + data) | {mem['flash_bytes']} B | |",
              f"| text / data / bss | {mem['text']} / {mem['data']} / {mem['bss']} | |",
              f"| stack, sum of every function's frame (upper bound) | {mem['stack_upper_bound_bytes']} B | |", "",
              f"Libc check: {mem['undefined_check']}", "",
              "Instructions are x86-64 (host -O2 build, callgrind, counted inside psf_hand_step only); "
              "sizes are the Cortex-M7 -Os target build.", ""]
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
