"""The resumable trial store (experiments._trial_store): round trip, atomicity, resume, mismatched and
corrupt files. The store does not care what the numbers are, so the results here are synthetic: a summary
that carries the spec's fields (as run_trial's does) and arrays of run_trial's dtypes and shapes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments._blind_trial import TrialResult, TrialSpec
from experiments._common import _plain
from experiments import _trial_store as trial_store
from experiments._trial_store import TrialStore

SCENE = "placed"  # the lead flips this to "blind" once experiments._blind_episode lands


def _result(spec: TrialSpec, frames: bool = False) -> TrialResult:
    """A synthetic result of ``spec``: run_trial's summary layout, arrays of its dtypes (float32 readings
    (T, 5), TCP (S, 3); uint8 frames (F, H, W, 3) with ``frames``)."""
    rng = np.random.default_rng(spec.seed)
    summary = {**spec.to_dict(), "category": "cylinder_d50", "material": "rigid", "success": True,
               "found": True, "grasped": True, "fracture": False, "dropped": False, "found_s": 0.0,
               "grasp_s": 3.813, "episode_s": 6.74, "contact_side": None,
               "object_xy_m": rng.normal(size=2).tolist(), "located_xy_m": None,
               "features": rng.normal(size=10).tolist(),
               "q_est_deg": [27.3, float("nan"), 32.5, 15.0, 28.5, 15.0, 25.1, 15.0, 27.7],
               "q_true_deg": None, "hand_events": [[3160, "GRASP_STARTED"], [3813, "READY"]]}
    arrays = {"tension_N": rng.normal(size=(700, 5)).astype(np.float32),
              "excursion_m": rng.normal(scale=1e-3, size=(700, 5)).astype(np.float32),
              "tcp_m": rng.normal(size=(35, 3)).astype(np.float32)}
    if frames:
        arrays["frames"] = rng.integers(0, 255, size=(3, 8, 8, 3), dtype=np.uint8)
    return TrialResult(summary, arrays)


def _spec(obj: str = "cylinder_d50_rigid", seed: int = 0, **kw) -> TrialSpec:
    return TrialSpec(obj, seed, scene=SCENE, **kw)


def test_saved_trial_loads_back_with_its_summary_and_bit_identical_arrays(tmp_path):
    store = TrialStore(tmp_path / "trials")
    spec = _spec(record_video=True)
    result = _result(spec, frames=True)
    path = store.save(result)
    assert path == tmp_path / "trials" / f"{spec.key()}.json"
    assert store.has(spec)
    back = store.load(spec)
    # the summary as JSON stores it: NaN -> None, everything else equal
    assert back.summary == _plain(result.summary)
    assert back.summary["q_est_deg"][1] is None
    # floats are stored to 6 decimals
    assert back.summary["features"] == pytest.approx(result.summary["features"], abs=5e-7, rel=0)
    # the video is not stored; every other array comes back bit-identical with its dtype and shape
    assert set(back.arrays) == {"tension_N", "excursion_m", "tcp_m"}
    for name, arr in back.arrays.items():
        assert arr.dtype == result.arrays[name].dtype and arr.shape == result.arrays[name].shape
        assert arr.tobytes() == result.arrays[name].tobytes()
    # the stored spec is the spec (record_video included, though the frames were dropped)
    assert json.loads(path.read_text())["spec"] == spec.to_dict()


def test_a_leftover_temp_file_or_an_npz_without_its_json_is_not_done(tmp_path):
    store = TrialStore(tmp_path)
    spec = _spec()
    # a kill while the JSON was being written: the npz in place, the JSON only as a temporary file
    store.save(_result(spec))
    json_path = store.json_path(spec)
    (tmp_path / f".{json_path.name}.x1y2.tmp").write_bytes(json_path.read_bytes()[:40])
    json_path.unlink()
    assert store.npz_path(spec).is_file()
    assert not store.has(spec)
    assert store.pending([spec]) == [spec]
    with pytest.raises(KeyError, match=spec.key()):
        store.load(spec)
    # re-running saves it over the leftovers
    store.save(_result(spec))
    assert store.has(spec)
    # a save leaves no temporary file of its own
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == \
        [f"{spec.key()}.json", f"{spec.key()}.npz"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [f".{json_path.name}.x1y2.tmp"]


def test_a_kill_while_overwriting_a_done_trial_leaves_it_not_done(tmp_path, monkeypatch):
    store = TrialStore(tmp_path)
    spec = _spec()
    store.save(_result(spec))
    real_write = trial_store._atomic_write

    def killed_before_the_json(path, write):
        if path.suffix == ".json":
            raise KeyboardInterrupt  # the kill: the new arrays are in place, the new JSON is not
        real_write(path, write)

    monkeypatch.setattr(trial_store, "_atomic_write", killed_before_the_json)
    newer = _result(TrialSpec(spec.object, spec.seed + 7, scene=SCENE))  # other arrays ...
    newer.summary["seed"] = spec.seed  # ... filed under the same trial
    with pytest.raises(KeyboardInterrupt):
        store.save(newer)
    # the old summary does not pair with the new arrays: the trial is re-run
    assert not store.has(spec)
    assert store.pending([spec]) == [spec]


def test_pending_after_saving_two_of_three_is_the_third(tmp_path):
    store = TrialStore(tmp_path)
    specs = [_spec("cylinder_d50_rigid", 0), _spec("cylinder_d50_soft12", 1), _spec("cylinder_d50_rigid", 2)]
    assert store.pending(specs) == specs
    store.save(_result(specs[0]))
    store.save(_result(specs[2]))
    assert store.pending(specs) == [specs[1]]
    assert [store.has(s) for s in specs] == [True, False, True]


def test_a_stored_trial_with_another_spec_under_the_same_key_raises_naming_the_file(tmp_path):
    store = TrialStore(tmp_path)
    stored = _spec(video_fps=25)
    store.save(_result(stored))
    asked = _spec(video_fps=10)  # same key (video settings are not in it), another trial
    assert asked.key() == stored.key()
    with pytest.raises(ValueError, match=rf"{stored.key()}\.json.*another --out"):
        store.has(asked)
    with pytest.raises(ValueError, match="another --out"):
        store.pending([asked])
    with pytest.raises(ValueError, match="another --out"):
        store.load(asked)


def test_a_corrupt_json_is_not_done_and_the_trial_is_rerun(tmp_path):
    store = TrialStore(tmp_path)
    spec = _spec()
    store.save(_result(spec))
    store.json_path(spec).write_text('{"format": 1, "spec": {"obj')  # truncated
    assert not store.has(spec)
    assert store.pending([spec]) == [spec]
    again = _result(spec)
    store.save(again)
    assert store.has(spec)
    assert store.load(spec).summary == _plain(again.summary)


def test_saving_a_summary_without_the_spec_fields_raises(tmp_path):
    store = TrialStore(tmp_path)
    result = _result(_spec())
    del result.summary["seed"]
    with pytest.raises(ValueError, match="seed"):
        store.save(result)
    assert list(tmp_path.iterdir()) == []
