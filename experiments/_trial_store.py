"""The resumable store of finished blind-grasp trials: one folder, two files per trial (issue 10 items 4-5).

``<key>.npz`` holds the trial's arrays (``tension_N``, ``excursion_m``, ``tcp_m``; never ``frames``: videos
are not stored) and ``<key>.json`` its spec and summary::

    {"format": 1, "spec": TrialSpec.to_dict(), "summary": {...}}

Each file is written to a temporary file in the same folder and ``os.replace``'d onto its name (atomic on
POSIX within one file system), the JSON last (an old JSON of the key is removed first): a trial counts as
done only when its JSON exists, so a run killed mid-write leaves no half trial, and ``--resume`` re-runs
exactly the trials without a JSON.

The summary is stored through :func:`experiments._common._plain` (JSON-ready: NaN -> null, floats rounded to
6 decimals), so :meth:`TrialStore.load` gives ``_plain(result.summary)``; the arrays come back bit-identical.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any, Dict, Iterable, List

import numpy as np

from experiments._blind_trial import TrialResult, TrialSpec
from experiments._common import _plain

FORMAT = 1
NOT_STORED = ("frames",)  # the episode video: written as MP4 by the report, not kept per trial
_SPEC_FIELDS = tuple(f.name for f in fields(TrialSpec))


def _atomic_write(path: Path, write) -> None:
    """Write ``path`` through ``write(file)`` on a temporary file beside it, then rename it into place."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())  # the data is on disk before the name points at it
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def spec_of(summary: Dict[str, Any]) -> TrialSpec:
    """The :class:`TrialSpec` whose fields a trial's summary repeats (``run_trial`` puts them all in it)."""
    missing = [name for name in _SPEC_FIELDS if name not in summary]
    if missing:
        raise ValueError(f"the summary lacks the spec fields {missing}: it is not a run_trial summary")
    return TrialSpec(**{name: summary[name] for name in _SPEC_FIELDS})


class TrialStore:
    """One folder of finished trials: ``<key>.npz`` (arrays) then ``<key>.json`` (summary + the spec), each
    written to a temporary file in the same folder and ``os.replace``'d, JSON last, so a trial counts as done
    only when its JSON exists (a kill mid-write leaves no half trial).

    A stored JSON whose spec differs from the requested one (same key, other fields, e.g. ``record_video``)
    raises ``ValueError`` naming the file; a corrupt JSON (or one without its npz) counts as not done, so the
    trial is re-run and overwritten.
    """

    def __init__(self, directory: Path) -> None:
        """``directory``: the store's folder (created if missing)."""
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def json_path(self, spec: TrialSpec) -> Path:
        """``<directory>/<key>.json``: the trial's spec and summary."""
        return self.directory / f"{spec.key()}.json"

    def npz_path(self, spec: TrialSpec) -> Path:
        """``<directory>/<key>.npz``: the trial's arrays."""
        return self.directory / f"{spec.key()}.npz"

    def _record(self, spec: TrialSpec) -> Dict[str, Any] | None:
        """The parsed JSON of ``spec``'s key, or None when the trial is not done (absent or unreadable)."""
        path = self.json_path(spec)
        try:
            record = json.loads(path.read_text())
        except (FileNotFoundError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if not (isinstance(record, dict) and record.get("format") == FORMAT
                and isinstance(record.get("spec"), dict) and isinstance(record.get("summary"), dict)):
            return None  # truncated by hand or another layout: re-run rather than guess
        if record["spec"] != _plain(spec.to_dict()):
            raise ValueError(f"{path} holds another trial under the same key (stored spec {record['spec']}, "
                             f"requested {spec.to_dict()}): use another --out folder or delete that file")
        if not self.npz_path(spec).is_file():
            return None  # its arrays were removed: the trial is incomplete
        return record

    def has(self, spec: TrialSpec) -> bool:
        """True when the trial is done: its JSON exists, parses, and its stored spec equals
        ``spec.to_dict()`` (ValueError when it holds another spec under the same key)."""
        return self._record(spec) is not None

    def save(self, result: TrialResult) -> Path:
        """Store a finished trial (its spec rebuilt from the summary's spec fields); ``arrays["frames"]`` is
        not stored. Returns the JSON's path (written last: the trial is done once it exists)."""
        spec = spec_of(result.summary)
        arrays = {k: np.asarray(v) for k, v in result.arrays.items() if k not in NOT_STORED}
        record = {"format": FORMAT, "spec": _plain(spec.to_dict()), "summary": _plain(result.summary)}
        text = (json.dumps(record, indent=1, allow_nan=False) + "\n").encode()
        path = self.json_path(spec)
        # overwriting a done trial: it stops counting as done before its arrays change, so a kill between
        # the two writes cannot pair the old summary with the new arrays
        path.unlink(missing_ok=True)
        _atomic_write(self.npz_path(spec), lambda f: np.savez_compressed(f, **arrays))
        _atomic_write(path, lambda f: f.write(text))
        return path

    def load(self, spec: TrialSpec) -> TrialResult:
        """The stored trial: summary as stored (``_plain``: NaN -> None, floats to 6 decimals), arrays
        bit-identical to the saved ones. KeyError when the trial is not done."""
        record = self._record(spec)
        if record is None:
            raise KeyError(f"trial {spec.key()} is not in {self.directory}")
        with np.load(self.npz_path(spec), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        return TrialResult(record["summary"], arrays)

    def pending(self, specs: Iterable[TrialSpec]) -> List[TrialSpec]:
        """The specs not done yet, in their order."""
        return [spec for spec in specs if not self.has(spec)]
