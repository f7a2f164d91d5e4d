"""Yaw-angle sweep: lambda_cr, LCO curve and lambda_max per placement configuration, one cached artifact per point.

The tasks (:func:`plan`, :mod:`panelflutter_cli.stages.sweep_plan`) are stages of their own: each
writes its artifact (kind ``sweep_point``, key = the modal key, the point's case sections and the
code fingerprint), so an interrupted sweep resumes from its finished points; the ``sweep``
artifact collects them. Tasks run on joblib (loky processes, or Dask through ``parallel_config``);
results are sorted by task, and every task (and the modal models built before the workers start)
runs with :data:`panelflutter_cli.stages.base.STAGE_BLAS_THREADS` BLAS threads, in this process and
in the workers alike (loky workers otherwise get cpu_count // n_jobs threads and the closed-loop
transients amplify the last-bit differences), so the numbers do not depend on the number of workers.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Callable

import numpy as np

from panelflutter_cli.case.digest import case_to_dict
from panelflutter_cli.case.schema import Case
from panelflutter_cli.case.validate import validate_case
from panelflutter_cli.control.config import ClosedLoopConfig, Controller, Flight, require_closed_loop
from panelflutter_cli.control.suppression import MAP_FIELDS, SuppressionMap
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.stages.base import Stage, StageRun, load_or_run, lookup, stage_blas
from panelflutter_cli.stages.lambda_max import LAMBDA_MAX, find_lambda_max, require_protocol
from panelflutter_cli.stages.lco import LCO, check_potential_flow, harmonic_balance
from panelflutter_cli.stages.modal import MODAL, ModalResult
from panelflutter_cli.stages.parallel import dispatch_calls
from panelflutter_cli.stages.sweep_plan import (BasePoint, LMAX_SUMMARY, LmaxPoint, Task, configurations,
                                                dispatch_order, point_case)
from panelflutter_cli.store.cache import cache_dir as resolve_cache_dir
from panelflutter_cli.store import cache as store_cache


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
        """Per configuration, per yaw: the lambda_max bracket ``[lambda_max, first_failure]`` on the
        protocol's grid (:mod:`panelflutter_cli.control.lambda_max`); None if absent."""
        return self.per_configuration(lambda p: [float(x) for x in p["grid_bracket"]] if p.get("grid_bracket") else None)

    def suppression_maps(self) -> dict:
        """Per configuration, per yaw: the point's suppression map (``lambda``, ``outcome``,
        ``peak_voltage``, ``decay_rate``, ``wmax_after``, ``open_loop`` lists; None if absent)."""
        return self.per_configuration(lambda p: {k: p["suppression_map"][k] for k in MAP_FIELDS}
                                      if p.get("suppression_map") else None)

    def per_configuration(self, value) -> dict:
        """Per configuration, per yaw: ``value(point summary)`` of its ``lmax`` point, or the summary's
        entry of that name when ``value`` is a str (None where there is no point)."""
        get = (lambda p: p.get(value)) if isinstance(value, str) else value
        yaws = self.yaw_deg.tolist()
        out = {k: [None] * len(yaws) for k in self.lambda_max}
        for p in self.points:
            if p.get("kind") == "lmax":
                out[p["configuration"]][yaws.index(p["yaw_deg"])] = get(p)
        return out

    def to_h5(self):
        names = list(self.lambda_max)
        lens = np.array([len(c["lambda"]) for c in self.lco], np.int64)
        ds = {"yaw_deg": self.yaw_deg, "lambda_cr": self.lambda_cr,
              "lambda_max": np.array([self.lambda_max[n] for n in names], float).reshape(len(names), self.yaw_deg.size),
              "lco_offsets": np.concatenate([[0], np.cumsum(lens)])}
        for k in ("lambda", "wmax_over_h", "frequency_hz"):
            ds[f"lco_{k}"] = np.concatenate([c[k] for c in self.lco] + [np.zeros(0)])
        points = [{k: v for k, v in p.items() if k not in ("protocol", "cached")} for p in self.points]
        protocol = next((p["protocol"] for p in self.points if p.get("protocol")), {})
        return ds, {"configurations": json.dumps(names), "points": json.dumps(points),
                    "lco_messages": json.dumps([c["message"] for c in self.lco]),
                    "protocol": json.dumps(protocol)}, None

    @classmethod
    def from_h5(cls, ds, attrs) -> "SweepResult":
        names = json.loads(attrs["configurations"])
        off = ds["lco_offsets"]
        msgs = json.loads(attrs["lco_messages"])
        lco = [dict({k: ds[f"lco_{k}"][off[i]:off[i + 1]] for k in ("lambda", "wmax_over_h", "frequency_hz")},
                    message=msgs[i]) for i in range(len(off) - 1)]
        points = [dict(p, cached=True) for p in json.loads(attrs["points"])]
        return cls(ds["yaw_deg"], ds["lambda_cr"], {n: ds["lambda_max"][i] for i, n in enumerate(names)},
                   lco, points, None, 0, True, 0.0)

    def to_json(self) -> dict:
        """``{"artifact", "yaw_deg", "lambda_cr", "lambda_max": {name: [...]}, "lambda_max_grid_bracket":
        {name: [[lo, hi], ...]}, "suppression_maps": {name: [per yaw {"lambda": [...], "outcome": [...],
        ...}]}, "lco": [per yaw {"lambda", "wmax_over_h", "frequency_hz", "message"}], "monotone_ok":
        {name: [...]}, "lambda_suppressed_max": {name: [...]}}`` plus bookkeeping (the artifact's LCO
        curves and the per-point protocol facts, None where a point has none)."""
        return {"artifact": None if self.artifact is None else str(self.artifact),
                "yaw_deg": self.yaw_deg.tolist(), "lambda_cr": self.lambda_cr.tolist(),
                "lambda_max": {k: v.tolist() for k, v in self.lambda_max.items()},
                "lambda_max_grid_bracket": self.grid_brackets(), "suppression_maps": self.suppression_maps(),
                "lco": [{k: (c[k] if k == "message" else np.asarray(c[k], float).tolist())
                         for k in ("lambda", "wmax_over_h", "frequency_hz", "message")} for c in self.lco],
                "monotone_ok": self.per_configuration("monotone_ok"),
                "lambda_suppressed_max": self.per_configuration("lambda_suppressed_max"),
                "cached": self.cached, "n_computed": self.n_computed, "wall_s": self.wall_s}

    def headline(self) -> dict:
        """``flutter cache ls`` numbers: yaws, configurations, lambda_cr range."""
        return {"n_yaw": int(self.yaw_deg.size), "configurations": list(self.lambda_max),
                "lambda_cr_min": float(np.min(self.lambda_cr)) if self.lambda_cr.size else None}


# ---------------------------------------------------------------------------------- one task
def _compute_base(model, case_pt: Case, label: str) -> BasePoint:
    fl = flutter_boundary(model, case_pt.aero.yaw_deg, case_pt.aero.ca)
    message = "ok"
    try:
        pts, _ = harmonic_balance(model, case_pt)
    except NumericalError as exc:  # keep lambda_cr; the LCO curve stays empty
        pts, message = [], f"LCO curve failed: {exc}"
    pts = [p for p in pts if p.converged]
    return BasePoint(label, float(fl.lambda_cr), float(fl.frequency_hz), [list(map(int, x)) for x in fl.mn], message,
                     np.array([p.lam for p in pts], float), np.array([p.wmax_over_h for p in pts], float),
                     np.array([p.frequency_hz for p in pts], float))


def _compute_lmax(model, case_pt: Case, label: str) -> LmaxPoint:
    """The lambda_max protocol of one (yaw, configuration), with ``jobs = 1`` (the sweep runs its
    tasks in parallel)."""
    try:
        res = find_lambda_max(model, case_pt)
        out, hist = res.to_dict(), res.search.history
    except NumericalError as exc:
        out = {"lambda_max": float("nan"), "lambda_cr": float("nan"), "bracket": [], "grid_bracket": [],
               "monotone_ok": False, "message": f"failed: {exc}", "protocol": {}}
        hist = ()
    smap = SuppressionMap.from_points(hist)
    summ = {k: out.get(k) for k in LMAX_SUMMARY}
    summ["suppression_map"] = smap.to_json()
    summ["n_simulations"] = sum(len(h.runs) for h in hist)
    return LmaxPoint(label, summ, np.array([h.lam for h in hist], float),
                     np.array([bool(h.suppressed) for h in hist], bool), np.array([h.wmax_after for h in hist], float),
                     smap)


def compute_point(task: Task, modal: ModalResult):
    """Compute one task on its modal model (no point cache). Tests replace this to count calls."""
    case_pt = validate_case(task.case, source=f"sweep task {task.index}")
    return (_compute_base if task.kind == "base" else _compute_lmax)(modal.model, case_pt, task.label())


def _compute_task(run: StageRun, modal: ModalResult):
    """One point on its modal model, with the potential-flow aerodynamics of the point's yaw attached
    (read or computed through the cache: :func:`panelflutter_cli.stages.aero.model_with_aero`)."""
    from panelflutter_cli.stages.aero import model_with_aero

    if run.case.aero.theory == "potential-flow":
        modal = dataclasses.replace(modal, model=model_with_aero(run, modal))
    return compute_point(run.options["task"], modal)


#: The point stages by task kind: the modal key plus the sections each task reads (those of the lco
#: stage for ``base``, of the closed-loop stages for ``lmax``).
POINT_STAGES = {"base": Stage("sweep_point", LCO.sections, _compute_task, BasePoint, MODAL),
                "lmax": Stage("sweep_point", LAMBDA_MAX.sections, _compute_task, LmaxPoint, MODAL)}


def point_key(kind: str, case_pt: Case) -> str:
    """Content key of a point artifact."""
    return POINT_STAGES[kind].key(case_pt, {"task": kind})


@dataclasses.dataclass(frozen=True)
class TaskOutcome:
    """A finished task: its index, its point result, whether it was read from the cache, seconds."""

    index: int
    point: BasePoint | LmaxPoint
    cached: bool
    wall_s: float = 0.0


def run_task(task: Task, cache_dir: str | None, fingerprint: str | None = None) -> TaskOutcome:
    """Worker entry point: the task's point stage (read or computed and written), with the stage
    BLAS thread count, whether in this process (``jobs=1``) or in a worker.

    ``cache_dir`` is a path (never an open file); None computes without caching. ``fingerprint`` is
    the source fingerprint of the process that dispatched the task (its keys are computed with it,
    :func:`panelflutter_cli.store.cache.pinned_fingerprint`, so that this process finds the modal
    models built before dispatch and the dispatcher finds the point; None: this process's own).
    """
    t0 = time.perf_counter()
    case_pt = validate_case(task.case, source=f"sweep task {task.index}")
    with store_cache.pinned_fingerprint(fingerprint), stage_blas():
        point, _, cached = load_or_run(POINT_STAGES[task.kind], case_pt, None if cache_dir is None else Path(cache_dir),
                                       params={"task": task.kind}, task=task)
    return TaskOutcome(task.index, point, cached, time.perf_counter() - t0)


def load_point(task: Task, cache_dir):
    """The task's finished point result, or None."""
    case_pt = validate_case(task.case, source=f"sweep task {task.index}")
    return lookup(POINT_STAGES[task.kind], case_pt, cache_dir, params={"task": task.kind})[2]


def plan(case: Case) -> list[Task]:
    """Tasks of the sweep in result order: per yaw the base task, then one per configuration."""
    confs = configurations(case)
    if confs and not Controller.parse(case.control.controller).feedback:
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




# ---------------------------------------------------------------------------------- execution
def warm_numba(case: Case, cache_dir) -> None:
    """Compile (or load) the numba kernels once in the parent so workers only reload them."""
    from panelflutter_cli.control.closedloop import simulate
    from panelflutter_cli.dynamics.lco_time import lco_time

    model = load_or_run(MODAL, case, cache_dir)[0].model
    lco_time(model, 0.0, case.aero.yaw_deg, case.aero.ca, t_max=1e-3)
    config = ClosedLoopConfig.from_case(case, model)
    if config.controller.feedback:
        simulate(model, Flight(0.0, case.aero.yaw_deg, case.aero.ca),
                 config.replace(duration=8.0 * config.dt, control_on=0.0, early_exit=False))


def _dispatch(tasks: list[Task], cache_dir, jobs: int, backend: str, scheduler):
    """Yield run_task results as they finish (unordered)."""
    from joblib import delayed

    cd = None if cache_dir is None else str(cache_dir)
    fp = store_cache.source_fingerprint()  # the workers key their artifacts as this process does
    yield from dispatch_calls((delayed(run_task)(t, cd, fp) for t in tasks), jobs, backend, scheduler)


def run_sweep(case: Case, cache_dir=None, no_cache: bool = False, jobs: int = 2, backend: str | None = None,
              scheduler: str | None = None, progress: Callable[[str], None] | None = None,
              on_point: Callable[[int, int], None] | None = None) -> SweepResult:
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
    on_point : callable(done, total), optional
        Called with ``done = 0`` before the first task is dispatched and after each finished one
        (``total`` = tasks to compute), e.g. for a progress bar.

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    if jobs < 1:
        raise CaseError(f"sweep: --jobs must be >= 1, got {jobs}")
    require_closed_loop(case, "sweep-yaw", lag_states=True)
    if case.aero.theory == "potential-flow":
        check_potential_flow(case)
        if plan_has_lmax(case):
            require_protocol(case)
    cdir = None if (no_cache or cache_dir is None) else resolve_cache_dir(cache_dir)
    tasks = plan(case)
    res, path, cached = load_or_run(SWEEP, case, cdir, progress=progress, params=sweep_params(tasks), tasks=tasks,
                                    jobs=jobs, backend=backend or case.sweep.backend,
                                    scheduler=scheduler or case.sweep.scheduler, on_point=on_point)
    return dataclasses.replace(res, artifact=path, cached=cached, wall_s=time.perf_counter() - t0)


def plan_has_lmax(case: Case) -> bool:
    """Whether the sweep runs the lambda_max protocol (it has configurations)."""
    return bool(configurations(case))


def sweep_params(tasks: list[Task]) -> dict:
    """Parameters of the sweep artifact's key: the keys of its points in order."""
    return {"points": [[t.kind, t.yaw_deg, t.configuration, t.key] for t in tasks]}


def _compute_sweep(run: StageRun, upstream) -> SweepResult:
    o, cdir = run.options, run.cache_dir
    tasks = o["tasks"]
    results: dict[int, TaskOutcome] = {}
    todo = []
    for t in tasks:
        got = load_point(t, cdir)
        if got is None:
            todo.append(t)
        else:
            results[t.index] = TaskOutcome(t.index, got, True)
    if results:
        run.say(f"sweep: {len(results)} of {len(tasks)} points read from the cache")
    if todo:
        _prepare(todo, cdir, o["jobs"] > 1 or o["backend"] == "dask")
        _collect(todo, results, cdir, run, o.get("on_point") or (lambda done, total: None))
    ordered = [results[t.index] for t in tasks]
    return _assemble(tasks, ordered, sum(not r.cached for r in ordered))


#: The sweep: no case sections of its own, its key is the list of its point keys.
SWEEP = Stage("sweep", (), _compute_sweep, SweepResult)


def _prepare(todo: list[Task], cdir, parallel: bool) -> None:
    """Build each needed modal model once (cached, with the stage BLAS thread count, as a worker
    would) and warm numba before workers start."""
    if cdir is None:
        return
    seen = set()
    with stage_blas():
        for t in todo:
            cp = validate_case(t.case)
            mk = MODAL.key(cp)
            if mk not in seen:
                seen.add(mk)
                load_or_run(MODAL, cp, cdir)
        lmax = [t for t in todo if t.kind == "lmax"]
        if parallel:
            warm_numba(validate_case((lmax or todo)[0].case), cdir)


def _collect(todo, results, cdir, run: StageRun, on_point) -> None:
    o = run.options
    by_index = {t.index: t for t in todo}
    on_point(0, len(todo))
    run.say(f"sweep: computing {len(todo)} point(s) with {o['jobs']} job(s) ({o['backend']})")
    for done, r in enumerate(_dispatch(dispatch_order(todo), cdir, o["jobs"], o["backend"], o["scheduler"]), 1):
        results[r.index] = r
        t = by_index[r.index]
        s = r.point.summary()
        what = (f"lambda_cr = {s['lambda_cr']:.1f}" if t.kind == "base"
                else f"lambda_max = {s['lambda_max']:.1f} ({s['message']})")
        on_point(done, len(todo))
        run.say(f"[{done}/{len(todo)}] {t.label()}: {what} in {r.wall_s:.1f} s")


def _assemble(tasks, ordered: list[TaskOutcome], n_computed) -> SweepResult:
    yaws = sorted({t.yaw_deg for t in tasks}, key=[t.yaw_deg for t in tasks].index)
    names = list(dict.fromkeys(t.configuration for t in tasks if t.kind == "lmax"))
    lcr = np.full(len(yaws), np.nan)
    lmax = {n: np.full(len(yaws), np.nan) for n in names}
    lco = [None] * len(yaws)
    points = []
    for t, r in zip(tasks, ordered):
        k = yaws.index(t.yaw_deg)
        p, s = r.point, r.point.summary()
        if t.kind == "base":
            lcr[k] = p.lambda_cr
            lco[k] = {"lambda": np.asarray(p.lco_lambda), "wmax_over_h": np.asarray(p.lco_wmax_over_h),
                      "frequency_hz": np.asarray(p.lco_frequency_hz), "message": p.message}
        else:
            lmax[t.configuration][k] = s["lambda_max"]
        points.append(dict(s, kind=t.kind, yaw_deg=t.yaw_deg, configuration=t.configuration, cached=r.cached))
    return SweepResult(np.array(yaws, float), lcr, lmax, lco, points, None, n_computed, False, 0.0)
