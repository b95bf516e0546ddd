"""Where the blind-grasp trials run: a local process pool (the default) or Ray tasks, locally or on a Ray
cluster (issue 10 item 5).

A trial is a pure function of its :class:`~experiments._blind_trial.TrialSpec` (``run_trial``), so the
backends only decide *where* each trial runs: the results are identical (summaries equal, arrays
bit-identical) whichever backend ran them (``tests/test_backend.py``). Results come back in the order of the
specs; ``on_result`` sees each one in the parent as soon as it completes, so the trial store
(:mod:`experiments._trial_store`) saves a finished trial at once and an interrupted run keeps it.

Ray is an optional extra (``pip install -e .[ray]``) and is imported only when ``backend="ray"``.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Dict, List, Optional, Sequence

from tqdm import tqdm

from experiments._blind_trial import TrialResult, TrialSpec, run_trial

BACKENDS = ("process", "ray")

TrialFn = Callable[[TrialSpec], TrialResult]
OnResult = Optional[Callable[[TrialSpec, TrialResult], None]]


class TrialError(RuntimeError):
    """A trial raised in its worker; the message names the failing spec's key, ``__cause__`` is the error."""


def _failed(spec: TrialSpec, err: BaseException) -> TrialError:
    return TrialError(f"trial {spec.key()} failed: {type(err).__name__}: {err}")


def _check(backend: str, workers: int) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    # bool is an int subclass: workers=True is a typo, not one worker
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1 (1 runs in-process), got {workers!r}")


def _run_inline(specs: Sequence[TrialSpec], fn: TrialFn, done: Callable[[int, TrialResult], None]) -> None:
    for i, spec in enumerate(specs):
        try:
            result = fn(spec)
        except Exception as err:
            raise _failed(spec, err) from err
        done(i, result)


def _run_pool(specs: Sequence[TrialSpec], fn: TrialFn, workers: int,
              done: Callable[[int, TrialResult], None]) -> None:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        index: Dict[Future, int] = {pool.submit(fn, spec): i for i, spec in enumerate(specs)}
        pending = set(index)
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                # several may finish together: hand them on in spec order (deterministic for on_result)
                for fut in sorted(finished, key=index.__getitem__):
                    i = index[fut]
                    try:
                        result = fut.result()
                    except Exception as err:
                        raise _failed(specs[i], err) from err
                    done(i, result)
        except BaseException:
            # a failed trial (or Ctrl-C, or on_result raising): queued trials are dropped, the running ones
            # finish in the pool's shutdown (their results are not saved)
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _ray_apply(fn: TrialFn, spec: TrialSpec) -> TrialResult:
    """The Ray task body: one trial in a Ray worker."""
    return fn(spec)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as err:
        raise ImportError("backend='ray' needs Ray, an optional extra of this package: pip install -e .[ray] "
                          "(in the repository root; into its .venv as scripts/test.sh does: "
                          ".venv/bin/python -m pip install --no-build-isolation -e '.[ray]')") from err
    return ray


def _writable(result: TrialResult) -> TrialResult:
    # ray.get maps numpy arrays read-only onto the shared object store: copy them so that a Ray result is
    # an ordinary, writable result like the process pool's (and does not pin the object store)
    return TrialResult(result.summary, {k: v.copy() for k, v in result.arrays.items()})


def _run_ray(specs: Sequence[TrialSpec], fn: TrialFn, workers: int, address: Optional[str],
             done: Callable[[int, TrialResult], None]) -> None:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        if address is not None:
            ray.init(address=address, log_to_driver=False)
        else:
            # address="local": always a fresh instance of our own, never someone else's cluster found through
            # RAY_ADDRESS or /tmp/ray (this machine is shared)
            ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1)(_ray_apply)
        fn_ref = ray.put(fn)
        index = {task.remote(fn_ref, spec): i for i, spec in enumerate(specs)}
        pending = list(index)
        try:
            while pending:
                finished, pending = ray.wait(pending, num_returns=1)
                for ref in finished:
                    i = index[ref]
                    try:
                        result = ray.get(ref)
                    except Exception as err:
                        # RayTaskError wraps the worker's exception; its cause is the original error
                        raise _failed(specs[i], getattr(err, "cause", None) or err) from err
                    done(i, _writable(result))
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


def run_trials(specs: Sequence[TrialSpec], *, backend: str = "process", workers: int = 2,
               address: Optional[str] = None, desc: str = "trials", on_result: OnResult = None,
               fn: TrialFn = run_trial) -> List[TrialResult]:
    """Run ``fn`` on every spec and return the results in the order of ``specs``.

    Args:
        specs: the trials (plain data; they cross process and Ray boundaries).
        backend: ``"process"``: a :class:`concurrent.futures.ProcessPoolExecutor` with ``max_workers=workers``
            (``workers=1`` runs the trials one after the other in this process, no pool); ``"ray"``: one Ray
            task per trial (``num_cpus=1``), collected with ``ray.wait`` as they complete.
        workers: number of trials run at once (>= 1). For Ray it is the local instance's ``num_cpus``; with
            an ``address`` the cluster's own CPUs decide and ``workers`` is not used.
        address: Ray only: the address of an existing Ray cluster (``ray.init(address=address)``, e.g.
            ``"auto"`` or ``"ray://head:10001"``); every node of that cluster must have this package installed
            (``pip install -e .[ray]`` in the same environment), since the tasks import ``experiments`` and the
            envs there. Without an address a local instance is started (``num_cpus=workers``, no dashboard,
            worker logs not forwarded). If Ray is already initialised in this process, that instance is used.
            ``ray.shutdown()`` is called afterwards only if this call started Ray.
        desc: the label of the tqdm progress bar (one tick per finished trial).
        on_result: called in this (the parent) process as ``on_result(spec, result)`` once per trial, in
            completion order, as soon as each trial completes (the store saves it there, so an interrupted run
            keeps every finished trial).
        fn: the trial function (a module-level function, so that it pickles by reference).

    Returns:
        ``[fn(spec) for spec in specs]``, computed on the chosen backend.

    Raises:
        ValueError: an unknown ``backend`` or a ``workers`` that is not an integer >= 1 (the message names the
            allowed values).
        ImportError: ``backend="ray"`` without Ray installed (the message says ``pip install -e .[ray]``).
        TrialError: a trial raised; the message names the failing spec's key and the error, ``__cause__``
            chains it. Trials not yet started are dropped; those finished before it went to ``on_result``.
    """
    _check(backend, workers)
    specs = list(specs)
    results: List[Optional[TrialResult]] = [None] * len(specs)
    if not specs:
        return []
    with tqdm(total=len(specs), desc=desc, unit="trial") as bar:
        def done(i: int, result: TrialResult) -> None:
            results[i] = result
            if on_result is not None:
                on_result(specs[i], result)
            bar.update(1)

        if backend == "ray":
            _run_ray(specs, fn, workers, address, done)
        elif workers == 1:
            _run_inline(specs, fn, done)
        else:
            _run_pool(specs, fn, workers, done)
    return results  # type: ignore[return-value]  (every slot filled: done() ran once per spec)
