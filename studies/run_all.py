"""Run the studies (the paper's, or all), draw their figures and collect a summary and a timing record.

Usage::

    python studies/run_all.py [--all] [--quick] [--out-dir=DIR] [--slots=N] [NAME_SUBSTRING ...]
    python studies/run_all.py --results [--out-dir=DIR]

* default (``make reproduce``): every figure and table of the paper (:data:`PAPER_PATTERNS`), full mode;
* ``--all`` (``make reproduce-all``): those and every study beyond the paper (:data:`BEYOND_PATTERNS`);
* ``--quick`` (``make reproduce-quick`` is ``--all --quick``): the quick variant of each study (a study
  whose module sets ``HAS_QUICK = False``, a diagnostic of the full model only, is skipped).

Each study's ``main(quick)`` returns a dict whose ``"summary"`` is a list of (quantity, ours, paper)
rows and writes its JSON; its ``plot(res)`` (if it has one) then writes its PNG(s). The rows of all
studies are printed as one table. A reproduction writes only into its output folder (``studies/out/``
unless ``--out-dir`` is given): the study files, ``summary.json`` (this run) and
``summary-<target>.json`` (``paper``, ``all``, ``paper-quick``, ``all-quick``), and one record per run
appended to ``timings.json`` (target, cold or warm cache, wall time per study, the machine's load).
Exit status 1 if any study or plot raised, or a study with a ``plot`` wrote no PNG (the failing
studies are listed).

``--results`` (``make results``, for the developers) turns the last runs into the committed record:
``summary-all.json`` of a complete full run becomes ``studies/summary_full.json``, the timing records
join ``studies/timings.json``, and the generated blocks of the README and the docs are rewritten from both
(:mod:`studies.readme_tables`); a folder with timing records but no full run (``make reproduce`` or
``make reproduce-quick`` only) adds its records and keeps the committed summary. Nothing else writes
outside the output folder. A timing record holds the load average at start, at the end and its mean
over the run (``load_mean``, sampled every 15 s), which tells a run beside other work from one alone.
"""
from __future__ import annotations

import importlib
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the paper's figures and tables (``make reproduce``)
PAPER_PATTERNS = ("fig*.py", "table*.py", "lambda_max*.py")
#: the studies beyond the paper (``make reproduce-all`` adds them)
BEYOND_PATTERNS = ("lqg_gap.py", "piston_theory_order.py", "continuation_panels.py", "thermal_*.py", "robust_*.py",
                   "potential_flow*.py", "layout_*.py")
#: every study
PATTERNS = PAPER_PATTERNS + BEYOND_PATTERNS
#: the committed summary of the full run that the README and the docs reflect (written by ``--results`` only)
SUMMARY_FULL = HERE / "summary_full.json"
#: the committed timing records of the reproduce targets (written by ``--results`` only)
TIMINGS = HERE / "timings.json"
#: timing records kept per (target, cache state) in :data:`TIMINGS`
N_TIMINGS = 4
#: cores the studies share (:func:`run_scheduled`): this machine's, at most 2 unless ``--slots=N``
SLOTS = max(1, min(2, os.cpu_count() or 1))
#: environment variable that tells a study's child the cores it was given (:func:`studies.common.study_jobs`)
STUDY_CORES_ENV = "FLUTTER_STUDY_CORES"
#: environment variables that set a child's BLAS threads (one-core studies run with one)
BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _terminate(signum, frame):
    """SIGTERM: unwind like Ctrl-C."""
    raise KeyboardInterrupt


def discover(filters=(), all_studies: bool = True) -> list[Path]:
    """Study scripts present in ``studies/`` (the paper's only unless ``all_studies``), sorted, optionally
    filtered by substrings."""
    files = sorted({p for pat in (PATTERNS if all_studies else PAPER_PATTERNS) for p in HERE.glob(pat)})
    return [p for p in files if not filters or any(f in p.stem for f in filters)]


def load(path: Path):
    """The study module of a file: imported as ``studies.<stem>`` (and kept in ``sys.modules``)
    when the file is one of ``studies/``, else loaded from its path under that name."""
    path = Path(path).resolve()
    if path.parent == HERE:
        return importlib.import_module(f"studies.{path.stem}")
    spec = importlib.util.spec_from_file_location(f"studies.{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _pngs(out: Path) -> dict[Path, int]:
    """PNG files in ``out`` and their modification times [ns]."""
    return {p: p.stat().st_mtime_ns for p in out.glob("*.png")} if out.is_dir() else {}


def cores(mod, quick: bool) -> int:
    """Cores a study keeps busy: its module's ``CORES`` (both modes), in quick mode ``CORES_QUICK`` when
    it sets one; default :data:`SLOTS` (a study that runs loky workers or is not marked)."""
    full = getattr(mod, "CORES", SLOTS)
    return int(getattr(mod, "CORES_QUICK", full) if quick else full)


def run(paths, quick: bool = False, slots: int = 1, tags=None) -> tuple[list[dict], list[str]]:
    """Run each study's ``main`` and ``plot``; returns per-study records (in the order of ``paths``) and
    the names of those that failed.

    A record: ``study, ok, wall_s`` (main), ``plot_wall_s``, ``summary`` rows, ``figures`` (file
    names of the PNGs written or rewritten by ``plot``, those whose name begins with the study's),
    ``facts`` (see :func:`studies.readme_tables.facts`) and, when it failed, ``error``.

    ``slots`` > 1: each study runs in a child process (:func:`run_scheduled`), two one-core studies side
    by side; ``slots`` = 1: one after the other in this process.
    """
    if slots > 1:
        return run_scheduled(paths, quick, slots)
    from studies import common, readme_tables

    records, failed = [], []
    for k, path in enumerate(paths, 1):
        tag = tags[k - 1] if tags else f"[{k}/{len(paths)}] {path.stem}"
        print(f"{tag} ...", flush=True)
        rec = {"study": path.stem, "ok": False, "wall_s": None, "plot_wall_s": None, "summary": [],
               "figures": [], "facts": {}}
        records.append(rec)
        t0 = time.perf_counter()
        stage = "main"
        try:
            mod = load(path)
            if quick and not getattr(mod, "HAS_QUICK", True):
                rec.update(ok=True, skipped="no quick mode (a study of the full model only)")
                print(f"{tag} skipped: no quick mode", flush=True)
                continue
            res = mod.main(quick=quick)
            rec["wall_s"] = time.perf_counter() - t0
            rec["summary"] = [list(r) for r in res.get("summary", [])]
            print(f"{tag} done in {rec['wall_s']:.1f} s ({len(rec['summary'])} summary rows)", flush=True)
            plot = getattr(mod, "plot", None)
            if plot is not None:
                stage = "plot"
                before = _pngs(common.out_dir())
                t1 = time.perf_counter()
                plot(res)
                rec["plot_wall_s"] = time.perf_counter() - t1
                after = _pngs(common.out_dir())
                rec["figures"] = sorted(p.name for p, t in after.items()
                                        if before.get(p) != t and p.name.startswith(path.stem))
                if not rec["figures"]:
                    raise RuntimeError(f"{path.stem}.plot wrote no PNG into {common.out_dir()}")
                print(f"{tag} plotted {', '.join(rec['figures'])} in {rec['plot_wall_s']:.1f} s", flush=True)
            stage = "facts"
            rec["facts"] = readme_tables.facts(path.stem, res)
            rec["ok"] = True
        except Exception as exc:  # report and continue with the next study
            traceback.print_exc()
            rec["error"] = f"{stage}: {exc!r}"
            failed.append(path.stem)
            print(f"{tag} FAILED in {stage} after {time.perf_counter() - t0:.1f} s: {exc!r}", flush=True)
    return records, failed


def _child(path: Path, quick: bool, tag: str, record: Path) -> list[str]:
    """The command line of a child that runs one study and writes its record (JSON) to ``record``."""
    from studies import common

    return [sys.executable, str(Path(__file__).resolve()), f"--one={path}", f"--record={record}",
            f"--tag={tag}", f"--out-dir={common.out_dir()}", *(["--quick"] if quick else [])]


def run_scheduled(paths, quick: bool = False, slots: int = SLOTS) -> tuple[list[dict], list[str]]:
    """:func:`run` with each study in a child process and ``slots`` cores shared among them.

    A study takes :func:`cores` slots (one for a study marked ``CORES = 1``, whose child then has one
    BLAS thread; all of them otherwise; the child finds its number in :data:`STUDY_CORES_ENV`, and a
    study with workers runs that many, :func:`studies.common.study_jobs`); the next study started is the first in ``paths`` order that fits
    the free slots, so two one-core studies run side by side and a study of all the cores runs alone.
    The children share the artifact cache (its locks let one compute an artifact the other then reads)
    and the output folder; their output lines are passed through as they come. Records come back in
    ``paths`` order whatever the finishing order. An interrupt ends the children (each exits with its
    own status) and is re-raised here.
    """
    import tempfile

    paths = [Path(p) for p in paths]
    need = [min(slots, cores(load(p), quick)) for p in paths]
    tags = [f"[{k}/{len(paths)}] {p.stem}" for k, p in enumerate(paths, 1)]
    records: list[dict | None] = [None] * len(paths)
    # one-core studies first, longest first by the last recorded run (unknown ones first): two of them
    # side by side end together (longest-processing-time order); the rest in ``paths`` order
    est = _estimates(quick)
    waiting = sorted(range(len(paths)), key=lambda i: (need[i] != 1, -est.get(paths[i].stem, float("inf"))
                                                       if need[i] == 1 else i))
    running = {}
    lock = threading.Lock()

    def pump(proc):
        for line in proc.stdout:
            with lock:
                sys.stdout.write(line)
                sys.stdout.flush()

    with tempfile.TemporaryDirectory(prefix="run_all-") as tmp:
        try:
            while waiting or running:
                free = slots - sum(need[i] for i in running)
                start = next((i for i in waiting if need[i] <= free), None)
                if start is not None:
                    waiting.remove(start)
                    env = dict(os.environ, **{STUDY_CORES_ENV: str(need[start])})
                    if need[start] == 1:
                        env.update({v: "1" for v in BLAS_ENV})
                    rec = Path(tmp) / f"{start}.json"
                    proc = subprocess.Popen(_child(paths[start], quick, tags[start], rec), env=env, text=True,
                                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=1)
                    th = threading.Thread(target=pump, args=(proc,), daemon=True)
                    th.start()
                    running[start] = (proc, th, rec)
                    continue
                time.sleep(0.2)
                for i, (proc, th, rec) in list(running.items()):
                    if proc.poll() is None:
                        continue
                    th.join()
                    del running[i]
                    try:
                        records[i] = json.loads(rec.read_text())
                    except (OSError, ValueError):
                        records[i] = {"study": paths[i].stem, "ok": False, "wall_s": None, "plot_wall_s": None,
                                      "summary": [], "figures": [], "facts": {},
                                      "error": f"child: exited with status {proc.returncode} and no record"}
                        print(f"{tags[i]} FAILED: its process exited with status {proc.returncode}", flush=True)
        except BaseException:
            for proc, th, _ in running.values():
                if proc.poll() is None:
                    proc.terminate()
            for proc, th, _ in running.values():
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                th.join(timeout=5)
            raise
    failed = [r["study"] for r in records if not r["ok"]]
    return records, failed


def _estimates(quick: bool) -> dict[str, float]:
    """Wall time [s] of each study in the newest timing record of a run of the same mode (quick or full):
    this output folder's, else the committed :data:`TIMINGS`; empty when there is none."""
    from studies import common

    for path in (common.out_dir() / "timings.json", TIMINGS):
        try:
            recs = [t for t in json.loads(path.read_text()) if t["target"].endswith("-quick") == quick]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        got: dict[str, float] = {}
        for t in recs:                      # newer records override older ones
            got.update({k: float(v) for k, v in t.get("studies", {}).items() if v is not None})
        if got:
            return got
    return {}


def _one(argv: list[str]) -> int:
    """``--one=PATH --record=FILE --tag=TAG [--quick]``: a child of :func:`run_scheduled`."""
    opt = {a.split("=", 1)[0]: a.split("=", 1)[1] for a in argv if a.startswith("--") and "=" in a}
    records, failed = run([Path(opt["--one"])], "--quick" in argv, tags=[opt["--tag"]])
    from studies import common

    Path(opt["--record"]).write_text(json.dumps(common._jsonable(records[0])))
    return 0


def target_name(all_studies: bool, quick: bool) -> str:
    """``paper`` / ``all``, with ``-quick`` for quick runs."""
    return ("all" if all_studies else "paper") + ("-quick" if quick else "")


def main(argv=None) -> int:
    """Command line entry; returns the exit status (0, or 1 if a study failed)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    quick, all_studies, results = "--quick" in argv, "--all" in argv, "--results" in argv
    out_dir = next((a.split("=", 1)[1] for a in argv if a.startswith("--out-dir=")), None)
    valued = ("--out-dir=", "--slots=", "--one=", "--record=", "--tag=")
    unknown = [a for a in argv if a.startswith("--") and a not in ("--quick", "--all", "--results")
               and not a.startswith(valued)]
    slots = next((a.split("=", 1)[1] for a in argv if a.startswith("--slots=")), str(SLOTS))
    if unknown or not slots.isdigit() or int(slots) < 1:
        print(f"run_all.py: unknown option(s) {unknown or [f'--slots={slots}']}; allowed: --all, --quick, "
              "--out-dir=DIR, --slots=N (N >= 1 cores shared by the studies), --results", file=sys.stderr)
        return 2
    filters = [a for a in argv if not a.startswith("--")]
    main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _terminate) if main_thread else None  # SIGTERM ends it as Ctrl-C
    if str(HERE.parent) not in sys.path:
        sys.path.insert(0, str(HERE.parent))
    from studies import common, readme_tables

    old_out = common.OUT
    if out_dir is not None:
        common.OUT = Path(out_dir).resolve()
    try:
        if any(a.startswith("--one=") for a in argv):
            return _one(argv)
        if results:
            return _results(common, readme_tables)
        return _main(quick, all_studies, filters, common, int(slots))
    except KeyboardInterrupt:
        print("run_all.py: interrupted; the finished studies' files are in the output folder, the "
              "interrupted ones wrote nothing half-done (their artifacts are atomic)", file=sys.stderr)
        return 130
    finally:
        common.OUT = old_out
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)


def _load() -> float | None:
    """The 1-minute load average (None where the platform has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


class _LoadSampler:
    """The 1-minute load average sampled every :data:`LOAD_PERIOD_S` seconds while a reproduction
    runs (a daemon thread); :meth:`stop` returns the mean of the samples, the start's and the end's
    included (None where the platform has no load average). It tells a run beside other work from one alone:
    a reproduction alone keeps the load near the cores it uses."""

    def __init__(self):
        self.samples = [v for v in (_load(),) if v is not None]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(LOAD_PERIOD_S):
            v = _load()
            if v is not None:
                self.samples.append(v)

    def stop(self) -> float | None:
        self._stop.set()
        v = _load()
        if v is not None:
            self.samples.append(v)
        return round(sum(self.samples) / len(self.samples), 2) if self.samples else None


#: period of the load samples of a run's timing record [s]
LOAD_PERIOD_S = 15.0


def _main(quick: bool, all_studies: bool, filters: list[str], common, slots: int = SLOTS) -> int:
    n_cached = sum(1 for _ in common.cache_dir().glob("*.h5"))
    target = target_name(all_studies, quick)
    load0, started = _load(), time.time()
    sampler = _LoadSampler()
    t0 = time.perf_counter()
    try:
        records, failed = run(discover(filters, all_studies), quick, slots=slots)
    finally:
        load_mean = sampler.stop()
    print()
    print(f"{'study':<26} {'quantity':<44} {'ours':>12} {'paper':>12}")
    for r in records:
        for q, ours, paper in r["summary"]:
            print(f"{r['study']:<26} {q:<44} {common._fmt(ours):>12} {common._fmt(paper):>12}")
    for r in records:
        wall = "-" if r["wall_s"] is None else f"{r['wall_s']:.1f} s"
        print(f"{r['study']:<26} {'OK' if r['ok'] else 'FAILED'} {wall}  {' '.join(r['figures'])}")
    total = time.perf_counter() - t0
    print(f"total {total:.1f} s ({target}, {'warm' if n_cached else 'cold'} cache)")
    commit, dirty = _git()
    summary = {"target": target, "quick": quick, "all": all_studies, "filters": filters, "total_wall_s": total,
               "cache_artifacts_at_start": n_cached,
               "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "git_commit": commit,
               "git_dirty": dirty, "versions": _versions(), "studies": records, "failed": failed}
    common.save_json("summary", summary)
    if not filters:
        common.save_json(f"summary-{target}", summary)
    timing = {"target": target, "cache": "warm" if n_cached else "cold", "total_wall_s": round(total, 1),
              "started_unix": round(started, 3),
              "load_at_start": load0, "load_at_end": _load(), "load_mean": load_mean, "cpus": os.cpu_count(),
              "finished_utc": summary["finished_utc"], "git_commit": commit, "complete": not filters and not failed,
              "slots": slots,
              "studies": {r["study"]: round(r["wall_s"], 1) for r in records if r["wall_s"] is not None}}
    path = common.out_dir() / "timings.json"
    try:
        earlier = json.loads(path.read_text())
    except (OSError, ValueError):
        earlier = []
    path.write_text(json.dumps(earlier + [timing], indent=1) + "\n")
    if failed:
        print("failed studies: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


def _results(common, readme_tables) -> int:
    """``--results``: the committed summary and timing records from the output folder, and the generated blocks."""
    src = common.out_dir() / "summary-all.json"
    try:
        new = [t for t in json.loads((common.out_dir() / "timings.json").read_text()) if t.get("complete")]
    except (OSError, ValueError):
        new = []
    try:
        data = json.loads(src.read_text())
    except (OSError, ValueError):
        data = None
    if data is None and not new:
        print(f"{src} is missing: run `make reproduce-all` first", file=sys.stderr)
        return 1
    if data is not None and (data.get("quick") or data.get("failed") or data.get("filters")):
        print(f"{src} is not a complete full run (quick, failed or filtered): run `make reproduce-all`", file=sys.stderr)
        return 1
    if data is not None:
        shutil.copyfile(src, SUMMARY_FULL)
    else:                                # timing records of other targets only: the committed summary stays
        print(f"{src} is missing: {SUMMARY_FULL.name} kept, the timing records of this folder merged")
    try:
        old = json.loads(TIMINGS.read_text())
    except (OSError, ValueError):
        old = []
    merged, seen = [], set()
    for t in old + new:                  # each record once (a run recorded twice is one run)
        tag = (t["target"], t.get("started_unix"), t["git_commit"])
        if tag not in seen:
            seen.add(tag)
            merged.append(t)
    kept = []
    for t in merged:                     # the last N_TIMINGS per (target, cache)
        same = [u for u in merged if (u["target"], u["cache"]) == (t["target"], t["cache"])]
        if t in same[-N_TIMINGS:]:
            kept.append(t)
    TIMINGS.write_text(json.dumps(kept, indent=1) + "\n")
    try:
        changed = readme_tables.update_pages(SUMMARY_FULL)
    except (KeyError, ValueError) as exc:   # a summary row the README names was renamed, or no markers
        print(f"{SUMMARY_FULL} written, but the README and docs blocks not updated: {exc}\nfix studies/readme_tables.py and "
              "run `python studies/readme_tables.py` (no recomputation needed)", file=sys.stderr)
        return 1
    print(f"{SUMMARY_FULL} {'written' if data is not None else 'kept'}, {TIMINGS} written; README and docs blocks "
          f"{'updated' if changed else 'unchanged'}")
    return 0


def _git() -> tuple[str | None, bool | None]:
    """Commit of the working tree and whether it has uncommitted changes (None if git is unavailable)."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=HERE,
                                    capture_output=True, text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return None, None
    return commit, dirty


def _versions() -> dict:
    """Versions of Python and of the numerical packages the studies ran with."""
    import platform
    from importlib import metadata

    try:
        from panelflutter_cli.versions import package_versions
    except ImportError:
        pass
    else:
        return {**package_versions(), "matplotlib": metadata.version("matplotlib")}
    out = {"python": platform.python_version()}
    for pkg in ("panelflutter-cli", "numpy", "scipy", "numba", "control", "h5py", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


if __name__ == "__main__":
    sys.exit(main())
