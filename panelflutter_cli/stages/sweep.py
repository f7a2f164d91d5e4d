"""Yaw-angle sweep: lambda_cr, LCO curve and lambda_max per placement configuration, one cached artifact per point.

A sweep is a list of :class:`Task` points: one ``base`` task per yaw (flutter boundary and the
harmonic-balance LCO curve of the case as given) and one ``lmax`` task per (yaw, configuration)
(:func:`panelflutter_cli.stages.control.find_lambda_max` with the configuration as ``piezo.patches``).
Each task writes its own artifact (kind ``sweep_point``, key = the point's case sections + code
fingerprint), so an interrupted sweep resumes from its finished points; the ``sweep`` artifact
collects them. Tasks run on joblib (loky processes, or Dask through ``parallel_config``); results
are sorted by task, and every task (and the modal models built before the workers start) runs with
:data:`panelflutter_cli.stages.control.STAGE_BLAS_THREADS` BLAS threads, in this process and in the
workers alike (loky workers otherwise get cpu_count // n_jobs threads and the closed-loop transients
amplify the last-bit differences), so the numbers do not depend on the number of workers.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from panelflutter_cli.store.artifacts import read_h5_verified, write_h5_atomic
from panelflutter_cli.store.cache import artifact_key, artifact_path, cache_dir as resolve_cache_dir
from panelflutter_cli.case.digest import case_to_dict, section_digest
from panelflutter_cli.case.schema import Case
from panelflutter_cli.case.validate import validate_case
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.stages.modal import load_or_build_modal, modal_key

POINT_KIND = "sweep_point"
SWEEP_KIND = "sweep"
#: Case sections each task kind depends on (besides the modal model).
TASK_SECTIONS = {"base": ["aero", "lco"], "lmax": ["aero", "control", "sensors", "simulation", "piezo"]}


@dataclasses.dataclass(frozen=True)
class Task:
    """One point of the sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (results are sorted by it).
    kind : {"base", "lmax"}
    yaw_deg : float
        Flow yaw angle [deg].
    configuration : str or None
        Configuration name (``lmax`` tasks).
    case : dict
        The point's case as a plain mapping (validated again by the worker).
    key : str
        Content key of the point artifact.
    """

    index: int
    kind: str
    yaw_deg: float
    configuration: str | None
    case: dict
    key: str

    def label(self) -> str:
        """``yaw 15 deg opt0`` or ``yaw 15 deg base``."""
        return f"yaw {self.yaw_deg:g} deg {self.configuration or 'base'}"


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """Collected sweep.

    Attributes
    ----------
    yaw_deg : ndarray, shape (k,)
        [deg].
    lambda_cr : ndarray, shape (k,)
        Linear flutter boundary of the case at each yaw.
    lambda_max : dict of str -> ndarray, shape (k,)
        lambda_max per configuration at each yaw.
    lco : list of dict
        Per yaw: ``lambda``, ``wmax_over_h``, ``frequency_hz`` arrays and ``message``.
    points : list of dict
        Every task's summary in task order (``cached`` tells whether it was read from the cache).
    artifact : Path or None
        The sweep artifact.
    n_computed : int
        Tasks computed in this call (0 for a finished sweep read back from the cache).
    cached : bool
        Whether the whole sweep artifact was read back.
    wall_s : float
    """

    yaw_deg: np.ndarray
    lambda_cr: np.ndarray
    lambda_max: dict
    lco: list
    points: list
    artifact: Path | None
    n_computed: int
    cached: bool
    wall_s: float

    def grid_brackets(self) -> dict:
        """Per configuration, per yaw: the lambda_max bracket ``[last suppressed, first failing]`` on the
        x1.3 search grid (robust to round-off, unlike the bisection value inside it); None if absent."""
        yaws = self.yaw_deg.tolist()
        out = {k: [None] * len(yaws) for k in self.lambda_max}
        for p in self.points:
            if p.get("kind") == "lmax" and p.get("grid_bracket"):
                out[p["configuration"]][yaws.index(p["yaw_deg"])] = [float(x) for x in p["grid_bracket"]]
        return out

    def to_json(self) -> dict:
        """``{"artifact", "yaw_deg", "lambda_cr", "lambda_max": {name: [...]}, "lambda_max_grid_bracket":
        {name: [[lo, hi], ...]}}`` plus bookkeeping."""
        return {"artifact": None if self.artifact is None else str(self.artifact),
                "yaw_deg": self.yaw_deg.tolist(), "lambda_cr": self.lambda_cr.tolist(),
                "lambda_max": {k: v.tolist() for k, v in self.lambda_max.items()},
                "lambda_max_grid_bracket": self.grid_brackets(),
                "cached": self.cached, "n_computed": self.n_computed, "wall_s": self.wall_s}


# ---------------------------------------------------------------------------------- planning
def configurations(case: Case) -> dict[str, list[dict]]:
    """``sweep.configurations`` as name -> list of ``{"name", "cells"}`` (empty when not given)."""
    confs = case.sweep.configurations or {}
    return {name: [{"name": p.name, "cells": list(p.cells)} for p in patches] for name, patches in confs.items()}


def with_configurations(case: Case, confs: dict, yaw_deg=None) -> Case:
    """The case with ``sweep.configurations`` set (name -> list of {name, cells}, or a dict with a
    ``"patches"`` entry as :func:`panelflutter_cli.placement.layout.optimal_configurations` returns it)
    and, if given, ``sweep.yaw_deg``."""
    d = case_to_dict(case)
    d["sweep"]["configurations"] = {n: [{"name": p["name"], "cells": list(p["cells"])}
                                        for p in (c["patches"] if isinstance(c, dict) else c)]
                                    for n, c in confs.items()}
    if yaw_deg is not None:
        d["sweep"]["yaw_deg"] = [float(y) for y in yaw_deg]
    return validate_case(d, source="sweep configurations")


def point_case(case: Case, yaw_deg: float, patches: list[dict] | None = None) -> Case:
    """The case at ``yaw_deg``, with ``patches`` (list of {name, cells}) replacing ``piezo.patches``.

    With a new configuration every patch acts and senses unless ``control.actuators`` /
    ``sensors.patches`` name patches that all exist in it; ``sensors.kind: displacement`` is kept.
    """
    d = case_to_dict(case)
    d["aero"]["yaw_deg"] = float(yaw_deg)
    if patches is not None:
        d["piezo"]["patches"] = [dict(p) for p in patches]
        names = {p["name"] for p in patches}
        if d["control"].get("actuators") is not None and not set(d["control"]["actuators"]) <= names:
            d["control"]["actuators"] = None
        if d["sensors"].get("patches") is not None and not set(d["sensors"]["patches"]) <= names:
            d["sensors"]["patches"] = None
    return validate_case(d, source=f"sweep point (yaw {yaw_deg:g} deg)")


def point_key(kind: str, case_pt: Case) -> str:
    """Content key of a point artifact: modal key, the sections the task reads, the code fingerprint."""
    return artifact_key(POINT_KIND, {"task": kind, "modal": modal_key(case_pt),
                                     "sections": section_digest(case_pt, TASK_SECTIONS[kind])})


def plan(case: Case) -> list[Task]:
    """Tasks of the sweep in result order: per yaw the base task, then one per configuration."""
    confs = configurations(case)
    if confs and case.control.controller == "none":
        raise CaseError("sweep.configurations: lambda_max needs a controller; set control.controller "
                        "(lqr, lqg or lqr-ekf)")
    tasks = []
    for yaw in case.sweep.yaw_deg:
        cb = point_case(case, yaw)
        tasks.append(Task(len(tasks), "base", float(yaw), None, case_to_dict(cb), point_key("base", cb)))
        for name, patches in confs.items():
            cp = point_case(case, yaw, patches)
            tasks.append(Task(len(tasks), "lmax", float(yaw), name, case_to_dict(cp), point_key("lmax", cp)))
    return tasks


# ---------------------------------------------------------------------------------- one task
def _compute_base(model, case_pt: Case) -> tuple[dict, dict]:
    from panelflutter_cli.dynamics.linear import flutter_boundary
    from panelflutter_cli.dynamics.lco_freq import lco_at_lambdas, lco_curve

    yaw, ca, lc = case_pt.aero.yaw_deg, case_pt.aero.ca, case_pt.lco
    fl = flutter_boundary(model, yaw, ca)
    summ = {"lambda_cr": float(fl.lambda_cr), "flutter_frequency_hz": float(fl.frequency_hz),
            "flutter_modes": [list(map(int, x)) for x in fl.mn], "message": "ok"}
    try:
        if lc.lam is not None:
            pts, _ = lco_at_lambdas(model, yaw, ca, lc.lam, lc.harmonics)
        else:
            pts, _ = lco_curve(model, yaw, ca, lc.amplitude_grid, lc.harmonics)
    except NumericalError as exc:  # keep lambda_cr; the LCO curve stays empty
        pts, summ["message"] = [], f"LCO curve failed: {exc}"
    pts = [p for p in pts if p.converged]
    ds = {"lco_lambda": np.array([p.lam for p in pts], float),
          "lco_wmax_over_h": np.array([p.wmax_over_h for p in pts], float),
          "lco_frequency_hz": np.array([p.frequency_hz for p in pts], float)}
    return summ, ds


def _compute_lmax(model, case_pt: Case) -> tuple[dict, dict]:
    from panelflutter_cli.stages.control import find_lambda_max

    try:
        out = find_lambda_max(model, case_pt)
    except NumericalError as exc:
        out = {"lambda_max": float("nan"), "lambda_cr": float("nan"), "bracket": [], "grid_bracket": [],
               "monotone_ok": False,
               "history": [], "message": f"failed: {exc}", "protocol": {}}
    hist = out.pop("history")
    ds = {"lam": np.array([h["lam"] for h in hist], float),
          "suppressed": np.array([bool(h["suppressed"]) for h in hist], bool),
          "wmax_after": np.array([h["wmax_after"] for h in hist], float)}
    summ = {k: out.get(k) for k in ("lambda_max", "lambda_cr", "bracket", "grid_bracket", "monotone_ok", "message",
                                     "protocol", "lambda_suppressed_max")}
    summ["n_simulations"] = len(hist)
    return summ, ds


def compute_point(task: Task, cache_dir: str | None) -> tuple[dict, dict]:
    """Compute one task (no point cache): ``(summary, datasets)``. Tests replace this to count calls.

    Runs with the fixed stage BLAS thread count (:func:`panelflutter_cli.stages.control.stage_blas`),
    whether in this process (``jobs=1``) or in a worker.
    """
    from panelflutter_cli.stages.control import stage_blas

    case_pt = validate_case(task.case, source=f"sweep task {task.index}")
    with stage_blas():
        model, _, _ = load_or_build_modal(case_pt, None if cache_dir is None else Path(cache_dir))
        return (_compute_base if task.kind == "base" else _compute_lmax)(model, case_pt)


def _point_path(cache_dir, task: Task) -> Path | None:
    return None if cache_dir is None else artifact_path(cache_dir, POINT_KIND, task.key)


def load_point(task: Task, cache_dir) -> tuple[dict, dict] | None:
    """The task's finished point artifact, or None."""
    path = _point_path(cache_dir, task)
    got = None if path is None else read_h5_verified(path, task.key, POINT_KIND)
    return None if got is None else (json.loads(got[1]["summary"]), got[0])


def run_task(task: Task, cache_dir: str | None) -> dict:
    """Worker entry point: read the point artifact or compute and write it.

    Parameters
    ----------
    task : Task
    cache_dir : str or None
        Path (never an open file); None computes without caching.

    Returns
    -------
    dict with ``index``, ``summary``, ``datasets``, ``cached``, ``wall_s``.
    """
    t0 = time.perf_counter()
    got = load_point(task, cache_dir)
    cached = got is not None
    if got is None:
        got = compute_point(task, cache_dir)
        path = _point_path(cache_dir, task)
        if path is not None:
            write_h5_atomic(path, got[1], {"summary": json.dumps(got[0]), "task": task.label()},
                            key=task.key, kind=POINT_KIND)
    return {"index": task.index, "summary": got[0], "datasets": got[1], "cached": cached,
            "wall_s": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------- execution
def warm_numba(case: Case, cache_dir) -> None:
    """Compile (or load) the numba kernels once in the parent so workers only reload them."""
    from panelflutter_cli.control.closedloop import simulate
    from panelflutter_cli.stages.control import sim_kwargs
    from panelflutter_cli.dynamics.lco_time import lco_time

    model, _, _ = load_or_build_modal(case, cache_dir)
    lco_time(model, 0.0, case.aero.yaw_deg, case.aero.ca, t_max=1e-3)
    if case.control.controller != "none":
        kw = sim_kwargs(model, case)
        simulate(model, 0.0, case.aero.yaw_deg, case.aero.ca, controller=case.control.controller,
                 duration=8.0 / kw["sample_rate_hz"], control_on=0.0, **kw)


#: Seconds to wait for a Dask scheduler before the address is reported unreachable (exit 2).
SCHEDULER_TIMEOUT_S = 10.0


def _dispatch(tasks: list[Task], cache_dir, jobs: int, backend: str, scheduler):
    """Yield run_task results as they finish (unordered)."""
    from joblib import Parallel, delayed, parallel_config

    cd = None if cache_dir is None else str(cache_dir)
    calls = (delayed(run_task)(t, cd) for t in tasks)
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
        yield from Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")(calls)
    else:
        raise CaseError(f"sweep: unknown backend {backend!r}; allowed: loky, dask")


def sweep_key(tasks: list[Task]) -> str:
    """Key of the sweep artifact: the keys of its points in order."""
    return artifact_key(SWEEP_KIND, {"points": [[t.kind, t.yaw_deg, t.configuration, t.key] for t in tasks]})


def run_sweep(case: Case, cache_dir=None, no_cache: bool = False, jobs: int = 2, backend: str | None = None,
              scheduler: str | None = None, progress: Callable[[str], None] | None = None,
              bar: bool = True) -> SweepResult:
    """Run (or read back) the yaw sweep of ``case``.

    Parameters
    ----------
    case : Case
        With ``sweep.yaw_deg`` and optional ``sweep.configurations``.
    cache_dir : path-like or None
        Artifact cache; None (or ``no_cache``) computes everything without artifacts.
    jobs : int
        loky worker processes (1 runs in this process).
    backend, scheduler : str, optional
        Default ``sweep.backend`` / ``sweep.scheduler``; ``"dask"`` needs a scheduler address.
    progress : callable(str), optional
        Receives one plain line per finished point.
    bar : bool
        tqdm progress bar on stderr.

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    backend = backend or case.sweep.backend
    scheduler = scheduler or case.sweep.scheduler
    if jobs < 1:
        raise CaseError(f"sweep: --jobs must be >= 1, got {jobs}")
    cdir = None if (no_cache or cache_dir is None) else resolve_cache_dir(cache_dir)
    tasks = plan(case)
    skey = sweep_key(tasks)
    spath = None if cdir is None else artifact_path(cdir, SWEEP_KIND, skey)
    if spath is not None:
        got = read_h5_verified(spath, skey, SWEEP_KIND)
        if got is not None:
            return _from_artifact(got, spath, time.perf_counter() - t0)
    say = progress or (lambda m: None)
    results: dict[int, dict] = {}
    todo = []
    for t in tasks:
        got = load_point(t, cdir)
        if got is None:
            todo.append(t)
        else:
            results[t.index] = {"index": t.index, "summary": got[0], "datasets": got[1], "cached": True}
    if results:
        say(f"sweep: {len(results)} of {len(tasks)} points read from the cache")
    if todo:
        _prepare(todo, cdir, jobs > 1 or backend == "dask")
        _collect(todo, results, cdir, jobs, backend, scheduler, say, bar)
    ordered = [results[t.index] for t in tasks]
    res = _assemble(tasks, ordered, spath, sum(not r["cached"] for r in ordered), time.perf_counter() - t0)
    if spath is not None:
        _save(spath, skey, res, ordered)
    return res


def _prepare(todo: list[Task], cdir, parallel: bool) -> None:
    """Build each needed modal model once (cached, with the stage BLAS thread count, as a worker
    would) and warm numba before workers start."""
    from panelflutter_cli.stages.control import stage_blas

    if cdir is None:
        return
    seen = set()
    with stage_blas():
        for t in todo:
            cp = validate_case(t.case)
            mk = modal_key(cp)
            if mk not in seen:
                seen.add(mk)
                load_or_build_modal(cp, cdir)
        lmax = [t for t in todo if t.kind == "lmax"]
        if parallel:
            warm_numba(validate_case((lmax or todo)[0].case), cdir)


def _collect(todo, results, cdir, jobs, backend, scheduler, say, bar) -> None:
    from tqdm import tqdm

    by_index = {t.index: t for t in todo}
    with tqdm(total=len(todo), file=sys.stderr, disable=not bar, desc="sweep-yaw", unit="point") as pbar:
        for done, r in enumerate(_dispatch(todo, cdir, jobs, backend, scheduler), 1):
            results[r["index"]] = r
            t = by_index[r["index"]]
            s = r["summary"]
            what = (f"lambda_cr = {s['lambda_cr']:.1f}" if t.kind == "base"
                    else f"lambda_max = {s['lambda_max']:.1f} ({s['message']})")
            line = f"[{done}/{len(todo)}] {t.label()}: {what} in {r['wall_s']:.1f} s"
            pbar.update(1)
            # one plain line per point; through tqdm when the bar is shown so the two do not mix
            pbar.write(line, file=sys.stderr) if bar else say(line)


def _assemble(tasks, ordered, spath, n_computed, wall) -> SweepResult:
    yaws = sorted({t.yaw_deg for t in tasks}, key=[t.yaw_deg for t in tasks].index)
    names = list(dict.fromkeys(t.configuration for t in tasks if t.kind == "lmax"))
    lcr = np.full(len(yaws), np.nan)
    lmax = {n: np.full(len(yaws), np.nan) for n in names}
    lco = [None] * len(yaws)
    points = []
    for t, r in zip(tasks, ordered):
        k = yaws.index(t.yaw_deg)
        s, ds = r["summary"], r["datasets"]
        if t.kind == "base":
            lcr[k] = s["lambda_cr"]
            lco[k] = {"lambda": np.asarray(ds["lco_lambda"]), "wmax_over_h": np.asarray(ds["lco_wmax_over_h"]),
                      "frequency_hz": np.asarray(ds["lco_frequency_hz"]), "message": s["message"]}
        else:
            lmax[t.configuration][k] = s["lambda_max"]
        points.append(dict(s, kind=t.kind, yaw_deg=t.yaw_deg, configuration=t.configuration, cached=r["cached"]))
    return SweepResult(np.array(yaws, float), lcr, lmax, lco, points, spath, n_computed, False, wall)


def _save(spath: Path, skey: str, res: SweepResult, ordered) -> None:
    names = list(res.lambda_max)
    lens = np.array([len(c["lambda"]) for c in res.lco], np.int64)
    ds = {"yaw_deg": res.yaw_deg, "lambda_cr": res.lambda_cr,
          "lambda_max": np.array([res.lambda_max[n] for n in names], float).reshape(len(names), res.yaw_deg.size),
          "lco_offsets": np.concatenate([[0], np.cumsum(lens)]),
          "lco_lambda": np.concatenate([c["lambda"] for c in res.lco] + [np.zeros(0)]),
          "lco_wmax_over_h": np.concatenate([c["wmax_over_h"] for c in res.lco] + [np.zeros(0)]),
          "lco_frequency_hz": np.concatenate([c["frequency_hz"] for c in res.lco] + [np.zeros(0)])}
    points = [{k: v for k, v in p.items() if k not in ("protocol", "cached")} for p in res.points]
    protocol = next((p["protocol"] for p in res.points if p.get("protocol")), {})
    write_h5_atomic(spath, ds, {"configurations": json.dumps(names), "points": json.dumps(points),
                                "lco_messages": json.dumps([c["message"] for c in res.lco]),
                                "protocol": json.dumps(protocol)}, key=skey, kind=SWEEP_KIND)


def _from_artifact(got, spath: Path, wall: float) -> SweepResult:
    ds, attrs = got
    names = json.loads(attrs["configurations"])
    off = ds["lco_offsets"]
    msgs = json.loads(attrs["lco_messages"])
    lco = [{"lambda": ds["lco_lambda"][off[i]:off[i + 1]], "wmax_over_h": ds["lco_wmax_over_h"][off[i]:off[i + 1]],
            "frequency_hz": ds["lco_frequency_hz"][off[i]:off[i + 1]], "message": msgs[i]}
           for i in range(len(off) - 1)]
    points = [dict(p, cached=True) for p in json.loads(attrs["points"])]
    return SweepResult(ds["yaw_deg"], ds["lambda_cr"], {n: ds["lambda_max"][i] for i, n in enumerate(names)},
                       lco, points, spath, 0, True, wall)
