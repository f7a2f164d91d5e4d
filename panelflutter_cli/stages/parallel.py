"""Parallel execution of independent stage tasks: joblib on loky worker processes, or on a Dask scheduler.

Used by the yaw sweep (:mod:`panelflutter_cli.stages.sweep`), the Monte Carlo runs
(:mod:`panelflutter_cli.stages.robust`), the rows of the thermal map
(:mod:`panelflutter_cli.stages.thermal_map`) and the runs of one lambda of the lambda_max protocol
(:func:`batch_runner`), and the artifacts of many cases of one stage (:func:`compute_cases`); results
come back unordered, callers sort them by task.
"""
from __future__ import annotations

from panelflutter_cli.errors import CaseError

__all__ = ["SCHEDULER_TIMEOUT_S", "batch_runner", "compute_cases", "dispatch_calls", "kill_loky_children"]


#: Seconds to wait for a Dask scheduler before the address is reported unreachable (exit 2).
SCHEDULER_TIMEOUT_S = 10.0


def dispatch_calls(calls, jobs: int, backend: str, scheduler):
    """Yield the results of joblib ``delayed`` calls as they finish (unordered): ``loky`` with ``jobs``
    worker processes, or ``dask`` on the scheduler at ``scheduler`` (CaseError when unreachable)."""
    from joblib import Parallel, parallel_config

    from panelflutter_cli.interrupt import ctrl_c_to_this_process_only

    if backend == "dask":
        from dask.distributed import Client

        if scheduler is None:
            raise CaseError("sweep: --backend dask needs --scheduler ADDRESS (or sweep.scheduler)")
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CaseError(f"sweep.scheduler / --scheduler: cannot reach the Dask scheduler {scheduler!r} "
                            f"within {SCHEDULER_TIMEOUT_S:g} s ({exc}); allowed: the address of a running "
                            f"scheduler, e.g. tcp://HOST:8786") from None
        with client, parallel_config(backend="dask"):
            yield from Parallel(n_jobs=-1, return_as="generator_unordered")(calls)
    elif backend == "loky":
        with ctrl_c_to_this_process_only():  # workers print no traceback on Ctrl-C; this process stops them
            try:
                yield from Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")(calls)
            except BaseException:  # an interrupt, a failed task, or the consumer gone (GeneratorExit)
                kill_loky_children()  # after joblib's abort: also a worker whose start was cut short
                raise
    else:
        raise CaseError(f"sweep: unknown backend {backend!r}; allowed: loky, dask")


#: What the command line of a loky worker process contains (``python -m ...popen_loky_posix``).
LOKY_WORKER_MODULE = b"loky.backend.popen_loky_posix"
#: Longest wait [s] for a killed worker to be reaped.
REAP_TIMEOUT_S = 2.0


def kill_loky_children() -> list[int]:
    """SIGKILL (and reap) every loky worker that is a child of this process; the pids. Linux
    (``/proc``) only, elsewhere a no-op.

    Called when a loky dispatch ends on an exception (an interrupt, mostly). joblib stops the workers
    its pool knows, but not one whose start the interrupt cut short: loky forks the worker, then
    writes the worker's pickled set-up to a pipe and only then records its pid. An interrupt in
    between leaves a worker that reads a truncated set-up once this process is gone and prints
    "LokyProcess-N failed with traceback ... EOFError" on the stdout it inherited, after the run's
    last line (seen in the CI run of b2a0773: the ``--json`` line of an interrupted ``sweep-yaw --jobs 2`` was no
    longer the last; reproduced by raising KeyboardInterrupt 15-20 ms into a 2-worker dispatch,
    tests/test_hostile.py). SIGKILL ends such a worker silently, whatever it was doing.
    """
    import os
    import signal
    import time

    if not os.path.isdir("/proc"):
        return []
    me, killed = os.getpid(), []
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat", "rb") as f:
                ppid = int(f.read().rpartition(b")")[2].split()[1])
            if ppid != me:
                continue
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                if LOKY_WORKER_MODULE not in f.read():
                    continue
            os.kill(int(entry.name), signal.SIGKILL)
            killed.append(int(entry.name))
        except (OSError, ValueError, IndexError):  # gone meanwhile, or not ours to kill
            continue
    deadline = time.monotonic() + REAP_TIMEOUT_S
    for pid in killed:  # reaped here unless the pool already did (ChildProcessError)
        try:
            while os.waitpid(pid, os.WNOHANG) == (0, 0) and time.monotonic() < deadline:
                time.sleep(0.005)
        except ChildProcessError:
            pass
    return killed


def _indexed(k: int, fn, args: tuple):
    """``(k, fn(*args))`` with the stage BLAS thread count (a worker task)."""
    from panelflutter_cli.stages.base import stage_blas

    with stage_blas():
        return k, fn(*args)


def batch_runner(jobs: int, backend: str = "loky", scheduler=None):
    """A ``run_batch(fn, arg_tuples) -> list`` that runs one batch on ``jobs`` workers
    (:func:`dispatch_calls`) and returns the results in the order of ``arg_tuples``; every task runs
    with the stage BLAS thread count."""
    from joblib import delayed

    def run_batch(fn, arg_tuples) -> list:
        calls = (delayed(_indexed)(k, fn, a) for k, a in enumerate(arg_tuples))
        return [r for _, r in sorted(dispatch_calls(calls, jobs, backend, scheduler), key=lambda kr: kr[0])]

    return run_batch


def _compute_case(stage, case, cache_dir: str) -> float:
    """Compute or read the artifact of ``stage`` for ``case`` (one worker); wall [s], 0 when read."""
    import time

    from panelflutter_cli.stages.base import load_or_run

    t0 = time.perf_counter()
    _, _, cached = load_or_run(stage, case, cache_dir)
    return 0.0 if cached else time.perf_counter() - t0


def compute_cases(stage, cases, cache_dir, jobs: int, progress=None) -> list[float]:
    """Compute (or read back) the cached artifact of ``stage`` for every case of ``cases``, ``jobs``
    cases side by side on loky workers, each case on one worker (its stage options at their defaults:
    for the lambda_max protocol one worker per search, whose result does not depend on it).

    Returns the wall time [s] of each case in ``cases`` order, 0 for one read from the cache. The
    caller then reads the artifacts back with :func:`panelflutter_cli.stages.base.load_or_run`.
    With ``jobs`` 1 the cases run here, one after the other. ``progress(line)`` receives a line per
    finished case.
    """
    from joblib import delayed

    cases, cache_dir = list(cases), str(cache_dir)
    walls = [0.0] * len(cases)

    def done(n: int, k: int, wall: float) -> None:
        walls[k] = wall
        if progress is not None:
            progress(f"{stage.kind}: {n}/{len(cases)} cases ({'read from the cache' if wall == 0 else f'{wall:.1f} s'})")

    if jobs <= 1 or len(cases) <= 1:
        for k, c in enumerate(cases):
            done(k + 1, k, _compute_case(stage, c, cache_dir))
        return walls
    calls = (delayed(_indexed)(k, _compute_case, (stage, c, cache_dir)) for k, c in enumerate(cases))
    for n, (k, wall) in enumerate(dispatch_calls(calls, jobs, "loky", None), 1):
        done(n, k, wall)
    return walls
