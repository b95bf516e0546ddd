"""Shared plumbing of the experiments: command line, output folder, paper figures, summary writing."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any, Dict

import numpy as np

PAPER = json.loads((Path(__file__).resolve().parent / "paper_figures.json").read_text())


def parse_args(name: str, description: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=description)
    ap.add_argument("--quick", action="store_true", help="reduced run (what the tests use)")
    ap.add_argument("--out", type=Path, default=Path("out"), help="output root (default: ./out)")
    return ap.parse_args()


def out_dir(root: Path, name: str) -> Path:
    d = Path(root) / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else round(float(x), 6)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_summary(directory: Path, summary: Dict[str, Any]) -> Path:
    """Write ``directory/summary.json`` atomically (a temporary file beside it, then ``os.replace``): an
    interrupted run leaves the previous summary or none, never half of one."""
    path = directory / "summary.json"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(_plain(summary), indent=2) + "\n")
    os.replace(tmp, path)
    return path


def within(value: float, target: float, rel: float) -> bool:
    return abs(value - target) <= rel * abs(target)
