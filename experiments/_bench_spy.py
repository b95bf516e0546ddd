"""``experiments.bench``'s sampling profile with py-spy (issue 12 item 7): a child process runs one bench scene
(``python -m experiments._bench_spy SCENE TICKS``) under ``py-spy record --format raw`` (1000 samples/s, no
instrumentation in the profiled process: small Python functions are not inflated as under a tracing
profiler), and the collapsed stacks are read back: the share of ``env.step`` (every sample under gymnasium's
outermost wrapper, ``OrderEnforcing.step``) spent in each named part (inclusive: a part's C calls, e.g.
``stepSimulation`` inside ``BulletSim.step``, are sampled on the Python frame that made them) and the frames
with the most self samples.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

STEP_FRAME = "OrderEnforcing.step ("  # gym.make's outermost wrapper: one env.step as a user calls it


def py_spy() -> Optional[str]:
    """The py-spy executable (beside this interpreter, else on PATH), or None."""
    local = Path(sys.executable).with_name("py-spy")
    return str(local) if local.is_file() else shutil.which("py-spy")


def _frame(f: str) -> Tuple[str, str]:
    """("Class.function" or "function", file path) of a py-spy frame ``name (path:line)``."""
    name, _, rest = f.rpartition(" (")
    return name, rest.rsplit(":", 1)[0]


def parse(raw: str, parts: Dict[str, Tuple[str, str]]) -> Dict[str, Any]:
    """Shares [%] of the samples under :data:`STEP_FRAME`: each of ``parts`` (label -> (function name, file
    suffix); inclusive, counted once per sample) and the 8 leaf frames with the most samples."""
    total = 0
    inclusive = {k: 0 for k in parts}
    leaves: Dict[str, int] = {}
    for line in raw.splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        frames = stack.split(";")
        at = next((i for i, f in enumerate(frames) if f.startswith(STEP_FRAME)), None)
        if at is None:
            continue
        n = int(count)
        total += n
        inside = [_frame(f) for f in frames[at:]]
        for label, (fn, suffix) in parts.items():
            if any(name.split(".")[-1] == fn and path.endswith(suffix) for name, path in inside):
                inclusive[label] += n
        name, path = inside[-1]
        key = f"{name} ({path.split('/')[-1]})"
        leaves[key] = leaves.get(key, 0) + n
    pct = (lambda n: 100.0 * n / total) if total else (lambda n: 0.0)
    top = sorted(leaves.items(), key=lambda kv: -kv[1])[:8]
    return {"step_samples": total, "parts_percent": {k: pct(v) for k, v in inclusive.items() if v},
            "top_self_percent": [[k, pct(v)] for k, v in top]}


def spy_scene(name: str, ticks: int, parts: Dict[str, Tuple[str, str]], rate: int = 1000) -> Dict[str, Any]:
    """Profile ``ticks`` ticks of scene ``name`` under py-spy in a child process (module docstring)."""
    exe = py_spy()
    if exe is None:
        raise RuntimeError("py-spy is not installed")
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "spy.txt"
        r = subprocess.run([exe, "record", "-r", str(rate), "-f", "raw", "-o", str(out), "--",
                            sys.executable, "-m", "experiments._bench_spy", name, str(ticks)],
                           cwd=root, capture_output=True, text=True, timeout=600)
        if r.returncode != 0 or not out.is_file():
            raise RuntimeError(f"py-spy failed ({r.returncode}): {r.stderr[-1500:]}")
        res = parse(out.read_text(), parts)
    return {"scene": name, "ticks": ticks, "profiler": f"py-spy {rate}/s", **res}


def _main(argv: List[str]) -> None:
    from ._bench_drivers import make_scene
    from ._bench_run import run_ticks

    driver = make_scene(argv[0])
    run_ticks(driver, int(argv[1]), 0)
    driver.env.close()


if __name__ == "__main__":
    _main(sys.argv[1:])
