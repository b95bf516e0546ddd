"""The trial backends (experiments._backend): the one Ray test of issue 10 item 5 (a small batch on a local
Ray instance, num_cpus=2, against the process pool: identical results), and the process pool's contract
(result order, on_result as each trial completes, in-process = pool, errors naming the trial, validation).

Only the Ray test and the in-process/pool comparison run real trials (a 'placed' trial is ~5 s of CPU); the
contract tests use small module-level trial functions (they must pickle by reference into the workers)."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments._backend import BACKENDS, TrialError, run_trials
from experiments._blind_trial import TrialResult, TrialSpec
from experiments._common import _plain
from experiments._trial_store import TrialStore

SCENE = "blind"  # the main job's scene (the backends do not depend on it)
SPECS = (TrialSpec("cylinder_d50_rigid", 0, scene=SCENE), TrialSpec("sphere_d65_soft6", 1, scene=SCENE))
FLAG_ENV = "TENDONHAND_TEST_BACKEND_FLAG"


def _echo(spec: TrialSpec) -> TrialResult:
    """A synthetic trial: the spec as summary, seeded arrays. Seed 0 waits until the parent's on_result has
    created the flag file (named by FLAG_ENV), which it does only after the other trials came back: it
    deadlocks (and fails after 60 s) unless on_result runs as each trial completes."""
    if spec.seed == 0 and FLAG_ENV in os.environ:
        flag, t0 = Path(os.environ[FLAG_ENV]), time.monotonic()
        while not flag.exists():
            if time.monotonic() - t0 > 60.0:
                raise TimeoutError("on_result was not called for the trials that had finished")
            time.sleep(0.01)
    rng = np.random.default_rng(spec.seed)
    return TrialResult({**spec.to_dict(), "pid": os.getpid()}, {"x": rng.normal(size=(4, 5)).astype(np.float32)})


def _fail_on_seed_1(spec: TrialSpec) -> TrialResult:
    if spec.seed == 1:
        raise ValueError("synthetic failure")
    return _echo(spec)


def _same(a: TrialResult, b: TrialResult) -> None:
    """Identical results: summaries equal to the last bit (compared as JSON text: float repr round-trips
    exactly, and NaN, e.g. an angle never estimated, equals NaN there), arrays byte for byte."""
    assert json.dumps(a.summary, sort_keys=True) == json.dumps(b.summary, sort_keys=True)
    assert set(a.arrays) == set(b.arrays)
    for name in a.arrays:
        assert a.arrays[name].dtype == b.arrays[name].dtype and a.arrays[name].shape == b.arrays[name].shape
        assert a.arrays[name].tobytes() == b.arrays[name].tobytes(), name


@pytest.fixture(scope="module")
def inline_result(tmp_path_factory):
    """The first real trial run in this process (workers=1), saved through a store; and that store."""
    store = TrialStore(tmp_path_factory.mktemp("inline_trials"))
    (result,) = run_trials(SPECS[:1], workers=1, on_result=lambda spec, r: store.save(r))
    return result, store


@pytest.fixture(scope="module")
def pool_results(inline_result):
    """The two real trials on the process pool (two workers). After the in-process run on purpose: that run
    solves the finger-model profiles once into the session's disk cache, which the pool's workers then load
    (else both workers solve the same profiles at once: ~10 s more CPU for this file, measured)."""
    return run_trials(SPECS, backend="process", workers=2, desc="pool")


def test_a_ray_batch_gives_the_process_pools_results_bit_for_bit(pool_results):
    pytest.importorskip("ray", reason="Ray is the optional extra: pip install -e .[ray]")
    import ray
    seen = []
    results = run_trials(SPECS, backend="ray", workers=2, desc="ray", on_result=lambda s, r: seen.append(s))
    assert not ray.is_initialized()  # the call started its own local instance and shut it down
    assert sorted(seen, key=SPECS.index) == list(SPECS)
    assert [r.summary["object"] for r in results] == [s.object for s in SPECS]
    for ray_result, pool_result in zip(results, pool_results):
        _same(ray_result, pool_result)
        assert ray_result.arrays["tension_N"].flags.writeable  # a plain array, not a view of the object store


def test_one_worker_runs_in_process_and_gives_the_pools_result(inline_result, pool_results):
    result, store = inline_result
    _same(result, pool_results[0])
    # the store keeps the real trial: its arrays bit-identical, its summary as JSON holds it
    stored = store.load(SPECS[0])
    _same(stored, TrialResult(_plain(result.summary), result.arrays))
    (echo,) = run_trials(SPECS[:1], workers=1, fn=_echo)
    assert echo.summary["pid"] == os.getpid()


def test_results_follow_the_specs_and_on_result_sees_each_trial_as_it_completes(tmp_path, monkeypatch):
    flag = tmp_path / "flag"
    monkeypatch.setenv(FLAG_ENV, str(flag))
    specs = [TrialSpec("cylinder_d50_rigid", s, scene=SCENE) for s in (0, 1, 2)]
    seen = []

    def on_result(spec: TrialSpec, result: TrialResult) -> None:
        assert result.summary["seed"] == spec.seed  # the spec and its own result
        seen.append(spec.seed)
        if set(seen) == {1, 2}:
            flag.touch()  # releases seed 0, which is still running in the other worker

    results = run_trials(specs, workers=2, fn=_echo, on_result=on_result)
    assert [r.summary["seed"] for r in results] == [0, 1, 2]
    assert sorted(seen[:2]) == [1, 2] and seen[2] == 0  # completion order, once per trial
    assert all(r.summary["pid"] != os.getpid() for r in results)  # they ran in the pool
    assert run_trials([], fn=_echo) == []


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_trial_raises_naming_its_key(workers):
    specs = [TrialSpec("cylinder_d50_rigid", 0, scene=SCENE), TrialSpec("sphere_d65_soft6", 1, scene=SCENE)]
    with pytest.raises(TrialError, match=rf"{specs[1].key()}.*ValueError: synthetic failure") as err:
        run_trials(specs, workers=workers, fn=_fail_on_seed_1)
    assert isinstance(err.value.__cause__, ValueError)


def test_a_run_stopped_by_a_failing_trial_keeps_the_trials_finished_before_it(tmp_path):
    store = TrialStore(tmp_path)
    specs = [TrialSpec("cylinder_d50_rigid", s, scene=SCENE) for s in (0, 1, 2)]
    with pytest.raises(TrialError, match=specs[1].key()):
        run_trials(specs, workers=1, fn=_fail_on_seed_1, on_result=lambda spec, r: store.save(r))
    assert store.pending(specs) == specs[1:]  # one after the other: seed 0 saved, seed 2 never started


@pytest.mark.parametrize("backend", ["pool", "Ray", ""])
def test_an_unknown_backend_raises_naming_the_allowed_ones(backend):
    with pytest.raises(ValueError, match=r"'process', 'ray'"):
        run_trials(SPECS, backend=backend, fn=_echo)
    assert BACKENDS == ("process", "ray")


@pytest.mark.parametrize("workers", [0, -2, 1.5, True, "2"])
def test_workers_must_be_a_positive_integer(workers):
    with pytest.raises(ValueError, match=r"integer >= 1"):
        run_trials(SPECS, workers=workers, fn=_echo)


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r"pip install -e \.\[ray\]"):
        run_trials(SPECS, backend="ray", fn=_echo)
