"""Careless and hostile use of every subcommand: exit 0, 1 or 2, never an internal error or a hang.

A property-based driver runs each subcommand on a small valid case with random ``--set``
overrides drawn from values within and just beyond each key's range, and asserts: exit status in
{0, 1, 2}; no "internal error" and no traceback; with ``--json`` exactly one JSON object on stdout
(the result or ``{"error", "exit_code"}``); wall time and memory under a bound. A second test
sends SIGINT or SIGTERM at seeded random moments to real ``flutter`` processes and asserts exit
130 (or a normal exit when the run finished first), one "interrupted" line, and a cache that a
later run trusts (no temporary files left, every artifact verified).
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from panelflutter_cli.cli.main import cli

FLUTTER = Path(sys.executable).with_name("flutter")

BASE = {
    "name": "hostile",
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "pzt5a", "thickness": 2.54e-4}, {"material": "aluminum", "thickness": 1.27e-3},
                         {"material": "pzt5a", "thickness": 2.54e-4}]},
    "mesh": {"nx": 6, "ny": 6}, "modes": {"count": 3, "mn_max": [3, 1]},
    "aero": {"yaw_deg": 0.0, "lambda": 500.0, "ca": 0.01}, "damping": {"modal_zeta": 0.01},
    "piezo": {"patches": [{"name": "le", "cells": [0, 1, 6, 7, 12, 13, 18, 19, 24, 25, 30, 31]},
                          {"name": "te", "cells": [4, 5, 10, 11, 16, 17, 22, 23, 28, 29, 34, 35]}]},
    "lco": {"method": "lum-ntf", "amplitudes": [0.2, 0.4]},
    "control": {"controller": "lqr", "r": 1.0},
    "simulation": {"duration": 0.04, "control_on": 0.01},
    "placement": {"yaw_deg": [0.0], "lambda": 400.0, "n_elements": 4},
    "sweep": {"yaw_deg": [0.0]},
}

#: key -> values within and just beyond its range (and a few absurd ones)
OVERRIDES = {
    "mesh.nx": [1, 2, 4, 6, 7, 201, -3, "x"],
    "mesh.ny": [2, 6, 0],
    "modes.count": [0, 1, 3, 5, 200],
    "modes.mn_max": ["[3,1]", "[1,1]", "[6,1]", "[0,1]", "[99,99]"],
    "aero.yaw_deg": [-400, -30, 0, 45, 90, 359.9, 360, 361, 720, "1e300", ".nan"],
    "aero.lambda": [-1, 0, 100, 500, 900, 1.0e5, 1.0e9],
    "aero.ca": [0, 0.01, 1, -0.1],
    "damping.modal_zeta": [0, 0.02, 0.99, 1, -1],
    "lco.method": ["lum-ntf", "time", "both", "none"],
    "lco.amplitudes": ["[0.1]", "[100]", "[1e6]", "[-1]", "[]"],
    "lco.lambda": ["[600]", "[1e9]", "[0]", "[-5]"],
    "lco.harmonics": [1, 3, 10, 0],
    "lco.t_end": [0.01, 0.2, 101, 1e5],
    "control.controller": ["none", "lqr", "lqg", "lqr-ekf", "pid"],
    "control.sample_rate_hz": [1, 10, 2000, 10000, 1e9],
    "control.r": [1e-9, 1, 1e9, 0],
    "simulation.duration": [1e-4, 0.02, 0.05, 100.1, 1e5],
    "simulation.control_on": [0, 0.01, 1],
    "placement.n_elements": [1, 4, 36, 37],
    "placement.yaw_deg": ["[0]", "[0, 90]", "[]", "[721]"],
    "sweep.yaw_deg": ["[0]", "[0, 45]", "[]"],
    "name": ["ok", "../../x", "", ".hidden", "a/b"],
    "piezo.patches": ["none", "[]"],
}

SUBCOMMANDS = {
    "build-modal": [],
    "lco": [],
    "simulate": [],
    "place": ["--out-dir", "{tmp}/out"],
    "sweep-yaw": ["--jobs", "1", "--no-progress"],
}

overrides = st.lists(st.sampled_from(sorted(OVERRIDES)).flatmap(
    lambda k: st.sampled_from(OVERRIDES[k]).map(lambda v: f"{k}={v}")), max_size=3)

COUNTS: dict[str, int] = {}
WALL_LIMIT_S, MEMORY_LIMIT_MB = 120.0, 1500.0


def _run(tmp: Path, sub: str, sets: list[str]):
    case = tmp / "case.yaml"
    case.write_text(yaml.safe_dump(BASE))
    args = [sub, str(case), "--json", "--cache-dir", str(tmp / "cache")]
    args += [a.format(tmp=tmp) for a in SUBCOMMANDS[sub]]
    for s in sets:
        args += ["--set", s]
    tracemalloc.start()
    t0 = time.perf_counter()
    r = CliRunner().invoke(cli, args, catch_exceptions=True)
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return r, wall, peak / 2**20


@pytest.mark.parametrize("sub", sorted(SUBCOMMANDS))
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(sets=overrides)
def test_random_cases_exit_cleanly(sub, sets, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hostile")
    r, wall, peak_mb = _run(tmp, sub, sets)
    COUNTS[sub] = COUNTS.get(sub, 0) + 1
    what = f"flutter {sub} --set {' --set '.join(sets)}"
    assert r.exit_code in (0, 1, 2), f"{what}: exit {r.exit_code}: {r.output[-2000:]} {r.exception!r}"
    assert r.exception is None or isinstance(r.exception, SystemExit), f"{what}: {r.exception!r}"
    assert "internal error" not in r.output, f"{what}: {r.output[-2000:]}"
    assert "Traceback" not in r.output, f"{what}: {r.output[-2000:]}"
    out = r.stdout.strip().splitlines()
    assert len(out) == 1, f"{what}: stdout is not one JSON line: {r.stdout[-2000:]!r}"
    payload = json.loads(out[0])
    if r.exit_code:
        assert payload.get("exit_code") == r.exit_code and payload.get("error"), f"{what}: {payload}"
    assert wall < WALL_LIMIT_S, f"{what}: {wall:.1f} s"
    assert peak_mb < MEMORY_LIMIT_MB, f"{what}: {peak_mb:.0f} MB traced"


#: Hostile inputs, each with the exit status it must give.
ISSUE_EXAMPLES = [
    ("simulate", ["piezo.patches=none", "control.controller=none"], (0,)),
    ("simulate", ["control.sample_rate_hz=10"], (2,)),
    ("place", ["placement.n_elements=37"], (2,)),
    ("lco", ["lco.lambda=[1e9]"], (0, 1)),
    ("lco", ["lco.amplitudes=[100]"], (2,)),
    ("build-modal", ["aero.yaw_deg=720"], (2,)),
    ("build-modal", ["aero.yaw_deg=1e300"], (2,)),
    ("build-modal", ["modes.count=200"], (2,)),
    ("build-modal", ["name=../../x"], (2,)),
    ("simulate", ["simulation.duration=1e5"], (2,)),
    ("build-modal", ["mesh.nx=200", "mesh.ny=200"], (2,)),
    ("simulate", ["aero.lambda=1e9", "control.controller=none"], (0, 1)),
    ("sweep-yaw", ["sweep.backend=dask", "sweep.scheduler=tcp://127.0.0.1:1"], (2,)),  # nothing listens
    ("sweep-yaw", ["sweep.backend=dask", "sweep.scheduler=not an address"], (2,)),
    ("simulate", ["modes.count=1", "simulation.search_lambda=null"], (0, 1)),
]


@pytest.mark.parametrize("sub,sets,codes", ISSUE_EXAMPLES, ids=[" ".join(e[1]) for e in ISSUE_EXAMPLES])
def test_issue_examples(sub, sets, codes, tmp_path):
    r, _, _ = _run(tmp_path, sub, sets)
    assert "internal error" not in r.output and "Traceback" not in r.output, r.output[-2000:]
    assert r.exit_code in codes, f"exit {r.exit_code}: {r.output[-2000:]}"
    json.loads(r.stdout.strip().splitlines()[-1])


def test_counts_reported():
    """The property-based test ran its examples (prints the counts with -s)."""
    print("hostile cases per subcommand:", COUNTS)
    if COUNTS:  # run after the parametrised test in the same session
        assert all(v >= 1 for v in COUNTS.values())


#: Runs that last far longer than the latest signal, and the stderr line after which each is in its
#: long phase (the LAPACK eigensolve in a child process, the compiled closed loop, the integrator, the
#: worker pool), so that two of the four signals land there: (arguments, that line).
INTERRUPT_RUNS = {
    "lco-time": (["lco", "--set", "lco.method=time", "--set", "lco.lambda=[1000]", "--set", "lco.t_end=100",
                  "--set", "lco.rtol=1e-14"], "integrating lambda="),
    "simulate": (["simulate", "--set", "control.controller=lqr-ekf", "--set", "simulation.duration=100"],
                 "open-loop LCO lambda="),
    "find-lambda-max": (["simulate", "--find-lambda-max", "--set", "simulation.duration=100"], "open-loop LCO lambda="),
    "sweep-yaw": (["sweep-yaw", "--jobs", "1", "--set", "sweep.yaw_deg=[0,45]", "--set", "simulation.duration=100",
                   "--set", "sweep.configurations={both: [{name: le, cells: [0, 6, 12]}, {name: te, cells: [5, 11, 17]}]}"],
                  "sweep: computing"),
    "sweep-yaw-jobs2": (["sweep-yaw", "--jobs", "2", "--set", "sweep.yaw_deg=[0,45]", "--set", "simulation.duration=100",
                         "--set", "sweep.configurations={both: [{name: le, cells: [0, 6, 12]}, {name: te, cells: [5, 11, 17]}]}"],
                        "sweep: computing"),
    "build-modal": (["build-modal", "--set", "mesh.nx=30", "--set", "mesh.ny=30"], "modal eigensolve of"),
}
#: Longest wait [s] for a run to reach its long phase (a loaded machine runs the start-up slowly).
PHASE_TIMEOUT_S = 180.0


def _artifacts_trusted(cache: Path, workers: bool = False) -> None:
    """Every artifact opens and verifies; no temporary file is left by the interrupted process.

    With worker processes (``workers``) a worker that its pool kills mid-write can leave its
    ``.<name>.<random>.tmp``, as after SIGKILL: never read by any run (tests/test_cache_faults.py)
    and removed by a later write once stale, so it is allowed there, and only there.
    """
    from panelflutter_cli.store.artifacts import read_h5_verified
    import h5py

    tmps = [p for p in cache.rglob("*") if p.name.endswith(".tmp")]
    assert workers or not tmps, sorted(p.name for p in cache.rglob("*"))
    assert all(p.name.startswith(".") for p in tmps), tmps  # never under an artifact's name
    for p in cache.glob("*.h5"):
        with h5py.File(p, "r") as f:
            key, kind = f.attrs["key"], f.attrs["kind"]
        assert read_h5_verified(p, key, kind) is not None, p


#: Longest time [s] from a signal to the end of the process, with two busy processes beside it on the
#: (2-core) machine: the run notices the signal at its next bytecode, or at the next interrupt poll of
#: a compiled loop (:data:`panelflutter_cli.interrupt.POLL_STEPS`), or after the library call it is in
#: (the longest: a block of in-plane solves of the 40 x 40 build, :data:`panelflutter_cli.fe.condense.SOLVE_BLOCK`;
#: the dense modal eigensolve runs in a child process that is killed, :mod:`panelflutter_cli.terminable`),
#: then cleans up (worker pools stopped, temporary files removed). Measured worst under that load: see the
#: printed table (``pytest -s``); the bound leaves room for a CI machine that is busier still.
LATENCY_BOUND_S = 10.0
#: (run, signal, delay [s], latency [s], phase) of every signal sent by the interrupt tests, printed at the end.
SIGNALS: list[tuple] = []


def _dispositions(sigint):
    """``preexec_fn`` of a ``flutter`` child: SIGINT ``sigint`` (SIG_DFL or SIG_IGN) and SIGTERM at its
    default, whatever the process that started pytest left them at (a background job of a
    non-interactive shell starts its children with SIGINT ignored, POSIX)."""
    def pre():
        signal.signal(signal.SIGINT, sigint)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return pre


@pytest.fixture
def busy_cores():
    """Two processes spinning on the CPU for the duration of the test (stopped after it)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"], preexec_fn=_dispositions(signal.SIG_IGN))
             for _ in range(2)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def _phase(err: str) -> str:
    """What the run was doing when the signal came: its last stderr line before "interrupted"."""
    lines = [ln.strip() for ln in err.splitlines() if ln.strip() and ln.strip() != "interrupted"]
    return lines[-1][:70] if lines else "start-up (imports, numba compilation)"


class _Run:
    """A ``flutter`` process in its own session whose stderr is read as it comes (so that a signal can
    follow a line), with SIGINT at ``sigint`` and SIGTERM at its default."""

    def __init__(self, name: str, case: Path, cache: Path, sigint, env=None, args=None):
        args, self.event = (args, None) if args is not None else INTERRUPT_RUNS[name]
        argv = [str(FLUTTER)] + args[:1] + [str(case), "--json", "--cache-dir", str(cache)] + args[1:]
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                                  start_new_session=True, preexec_fn=_dispositions(sigint))
        self.lines: list[str] = []
        self.seen = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.p.stderr:
            self.lines.append(line)
            if self.event and self.event in line:
                self.seen.set()

    def wait_for_phase(self) -> None:
        assert self.seen.wait(PHASE_TIMEOUT_S) or self.p.poll() is not None, \
            f"no {self.event!r} line within {PHASE_TIMEOUT_S:g} s: {''.join(self.lines)[-2000:]}"

    def finish(self, timeout: float) -> tuple[str, str]:
        try:
            out = self.p.stdout.read() if self.p.wait(timeout) is not None else ""
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
            out = self.p.stdout.read()
        self.reader.join(10)
        self.p.stdout.close()
        self.p.stderr.close()
        return out, "".join(self.lines)


def _interrupted(run: _Run, name: str, sig, when: str) -> float:
    """Send ``sig`` to the process group of ``run``; assert exit 130, one "interrupted" JSON line, no
    traceback, within :data:`LATENCY_BOUND_S`; returns the latency [s]."""
    phase = _phase("".join(run.lines))
    t0 = time.monotonic()
    os.killpg(run.p.pid, sig)
    out, err = run.finish(LATENCY_BOUND_S + 60)
    latency = time.monotonic() - t0
    SIGNALS.append((name, sig.name, when, latency, phase))
    what = f"{name} {sig.name} {when}"
    assert run.p.returncode == 130, f"{what}: exit {run.p.returncode} after {latency:.1f} s\n{err[-3000:]}"
    assert "Traceback" not in err and "internal error" not in err, err[-3000:]
    assert json.loads(out.strip().splitlines()[-1]) == {"error": "interrupted", "exit_code": 130}, out
    assert latency < LATENCY_BOUND_S, f"{what}: ended {latency:.1f} s after the signal\n{err[-3000:]}"
    return latency


@pytest.mark.skipif(not FLUTTER.exists(), reason="console script not installed")
@pytest.mark.parametrize("name", sorted(INTERRUPT_RUNS))
def test_interrupt_exits_130_and_leaves_a_clean_cache(name, tmp_path, busy_cores):
    """Four runs, two busy processes beside each: SIGINT and SIGTERM at seeded random moments of the
    start-up (imports, numba compilation; 0.2-3 s), then SIGINT and SIGTERM 0-0.5 s after the run
    reached its long phase (:data:`INTERRUPT_RUNS`). Each ends with 130 within :data:`LATENCY_BOUND_S`
    and leaves a cache that a later run trusts. The child starts with SIGINT and SIGTERM at their
    defaults, so the test does not depend on how pytest was launched."""
    rng = random.Random(f"interrupt-{name}")
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(BASE))
    early = sorted(rng.uniform(0.2, 3.0) for _ in range(2))
    late = [rng.uniform(0.0, 0.5) for _ in range(2)]
    plan = [(signal.SIGINT, early[0], False), (signal.SIGTERM, early[1], False),
            (signal.SIGINT, late[0], True), (signal.SIGTERM, late[1], True)]
    sent = 0
    jobs = INTERRUPT_RUNS[name][0]
    workers = "--jobs" in jobs and jobs[jobs.index("--jobs") + 1] != "1"
    for k, (sig, delay, after_phase) in enumerate(plan):
        cache = tmp_path / f"cache{k}"  # fresh: a reused cache would let later runs finish first
        run = _Run(name, case, cache, signal.SIG_DFL)
        if after_phase:
            run.wait_for_phase()
        time.sleep(delay)
        if run.p.poll() is None:
            _interrupted(run, name, sig, f"{delay:.2f} s after {'its long phase began' if after_phase else 'the start'}")
            sent += 1
        else:
            run.finish(60)
            assert run.p.returncode in (0, 1, 2), run.p.returncode
        _artifacts_trusted(cache, workers=workers)
    assert sent == 4, f"only {sent} of 4 runs were still going when signalled: make the run longer"


@pytest.mark.skipif(not FLUTTER.exists(), reason="console script not installed")
def test_interrupt_while_an_artifact_is_written_leaves_no_file(tmp_path):
    """SIGINT, then SIGTERM, while the modal artifact is being written (the test hook sleeps inside the
    atomic write, after the datasets): exit 130, no temporary file, no artifact."""
    from panelflutter_cli.store.artifacts import WRITE_DELAY_ENV

    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(BASE))
    for k, sig in enumerate((signal.SIGINT, signal.SIGTERM)):
        cache = tmp_path / f"cache{k}"
        run = _Run("build-modal", case, cache, signal.SIG_DFL, env=dict(os.environ, **{WRITE_DELAY_ENV: "30"}),
                   args=["build-modal"])
        deadline = time.monotonic() + PHASE_TIMEOUT_S
        while not [t for t in cache.glob(".*.tmp") if t.stat().st_size > 0]:
            assert run.p.poll() is None, "".join(run.lines)[-2000:]
            assert time.monotonic() < deadline, "no temporary file appeared"
            time.sleep(0.05)
        _interrupted(run, "build-modal (writing)", sig, "while writing the artifact")
        assert sorted(p.name for p in cache.rglob("*") if p.is_file() and not p.name.endswith(".lock")) == []


@pytest.mark.skipif(not FLUTTER.exists(), reason="console script not installed")
@pytest.mark.parametrize("name", ["simulate", "build-modal"])
def test_inherited_sigint_ignored_is_kept_and_sigterm_still_ends_the_run(name, tmp_path):
    """The rule (docs, "Interrupts"): a run started with SIGINT ignored (``nohup``, ``cmd &`` in a
    script: POSIX starts such jobs so) keeps ignoring it, as Python does: a Ctrl-C meant for the
    terminal's foreground job does not end it. SIGTERM always ends a run with 130."""
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(BASE))
    run = _Run(name, case, tmp_path / "cache", signal.SIG_IGN)
    try:
        run.wait_for_phase()
        assert run.p.poll() is None, "the run ended before the signal"
        os.killpg(run.p.pid, signal.SIGINT)
        time.sleep(2.0)
        assert run.p.poll() is None, f"SIGINT ended a run that inherited it ignored: exit {run.p.returncode}"
        _interrupted(run, name + " (SIGINT ignored)", signal.SIGTERM, "2 s after an ignored SIGINT")
    finally:
        if run.p.poll() is None:
            run.p.kill()
            run.finish(10)
    _artifacts_trusted(tmp_path / "cache")


def test_signals_reported():
    """The signals the interrupt tests sent (printed with ``pytest -s``): count, phases, worst latency."""
    if not SIGNALS:
        pytest.skip("no interrupt test ran in this session")
    print(f"\n{len(SIGNALS)} signals; worst latency {max(s[3] for s in SIGNALS):.2f} s (bound {LATENCY_BOUND_S:g} s)")
    for name, sig, when, latency, phase in SIGNALS:
        print(f"  {name:<30} {sig:<8} {when:<40} ended {latency:5.2f} s later; last line: {phase}")


def test_interrupt_swallowed_by_a_finaliser_is_redelivered(monkeypatch):
    """Python "ignores" a KeyboardInterrupt raised in a finaliser or weakref callback (a traceback,
    and the run goes on: seen as exit 0 after SIGTERM). The console script's unraisable hook sends
    the interrupt again, outside the finaliser, unless the run is already ending because of one."""
    from panelflutter_cli import interrupt
    from panelflutter_cli.cli import entry

    class Info:
        exc_value = KeyboardInterrupt()

    got = []
    old = signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    try:
        monkeypatch.setattr(interrupt, "_INTERRUPTED", [False])
        entry._unraisable(Info())
        deadline = time.time() + 2.0
        while not got and time.time() < deadline:
            time.sleep(0.01)
        assert got == [signal.SIGINT]
        interrupt._INTERRUPTED[0] = True  # already ending: dropped silently
        entry._unraisable(Info())
        time.sleep(0.2)
        assert got == [signal.SIGINT]
    finally:
        signal.signal(signal.SIGINT, old)


def test_interrupt_during_start_up_import_is_an_interrupt(monkeypatch, capsys):
    """A KeyboardInterrupt landing in a C extension's module initialisation surfaces as
    ``ImportError: initialization failed`` (seen with scipy's HiGHS module under SIGTERM): still exit 130."""
    from panelflutter_cli.cli import entry

    class Failing:
        def find_spec(self, name, path=None, target=None):
            if name == "panelflutter_cli.cli.main":
                try:
                    raise KeyboardInterrupt
                except KeyboardInterrupt as ki:
                    raise ImportError("initialization failed") from ki
            return None

    monkeypatch.delitem(sys.modules, "panelflutter_cli.cli.main")
    monkeypatch.setattr(sys, "meta_path", [Failing()] + sys.meta_path)
    from panelflutter_cli import interrupt
    monkeypatch.setattr(interrupt, "mark_interrupted", lambda ignore_signals=False: None)
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)  # main() installs its own
    old_term = signal.getsignal(signal.SIGTERM)
    assert entry.main(["lco", "x.yaml", "--json"]) == entry.EXIT_INTERRUPTED
    out = capsys.readouterr()
    assert "Traceback" not in out.err and json.loads(out.out.strip()) == {"error": "interrupted", "exit_code": 130}
    try:  # a plain ImportError stays an error
        class Plain(Failing):
            def find_spec(self, name, path=None, target=None):
                if name == "panelflutter_cli.cli.main":
                    raise ImportError("no module")
        sys.meta_path[0] = Plain()
        with pytest.raises(ImportError):
            entry.main(["lco", "x.yaml"])
    finally:
        sys.meta_path.pop(0)
        signal.signal(signal.SIGTERM, old_term)


def test_interrupt_printed_and_dropped_by_a_c_extension_is_an_interrupt(monkeypatch, capsys):
    """numba's ``_dispatcher`` initialisation, interrupted, prints the KeyboardInterrupt itself
    (``PyErr_Print``, through ``sys.excepthook``) and raises a plain ImportError with no link to it
    (seen in CI: "ImportError: numba._devicearray failed to import", exit 1). The SIGINT handler of
    the start-up remembers the signal: exit 130, and nothing printed but the one line."""
    from panelflutter_cli.cli import entry

    class NumbaLike:
        def find_spec(self, name, path=None, target=None):
            if name == "panelflutter_cli.cli.main":
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(1.0)  # the handler runs here
                except KeyboardInterrupt:
                    sys.excepthook(*sys.exc_info())  # what PyErr_Print does
                raise ImportError("numba._devicearray failed to import")
            return None

    monkeypatch.delitem(sys.modules, "panelflutter_cli.cli.main")
    monkeypatch.setattr(sys, "meta_path", [NumbaLike()] + sys.meta_path)
    from panelflutter_cli import interrupt
    monkeypatch.setattr(interrupt, "mark_interrupted", lambda ignore_signals=False: None)
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    old_term, old_int = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert entry.main(["lco", "x.yaml", "--json"]) == entry.EXIT_INTERRUPTED
        out = capsys.readouterr()
        assert out.err == "interrupted\n", out.err
        assert json.loads(out.out.strip()) == {"error": "interrupted", "exit_code": 130}
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored after start-up
        assert sys.excepthook is sys.__excepthook__ or sys.excepthook is not entry._start_up_excepthook
    finally:
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads signal masks from /proc")
def test_worker_processes_never_see_ctrl_c_but_this_process_does():
    """Processes started inside ``ctrl_c_to_this_process_only`` have SIGINT blocked (a terminal's
    Ctrl-C reaches the whole group; a worker would print a traceback); a SIGINT to the group
    still raises KeyboardInterrupt here."""
    from panelflutter_cli.interrupt import ctrl_c_to_this_process_only

    code = ("import time\n"
            "print([l.split()[1] for l in open('/proc/self/status') if l.startswith('SigBlk')][0], flush=True)\n"
            "time.sleep(30)\n")
    child = None
    got = None
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with ctrl_c_to_this_process_only():
            child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
            blocked = int(child.stdout.readline(), 16)
            assert blocked & (1 << (signal.SIGINT - 1)), f"{blocked:x}"
            os.kill(child.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches it: blocked, it sleeps on
            try:
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(200):
                    time.sleep(0.01)
            except KeyboardInterrupt:
                got = "interrupt"
        assert got == "interrupt"
        time.sleep(0.2)
        assert child.poll() is None  # SIGINT never reached the child: still sleeping
    finally:
        signal.signal(signal.SIGINT, old)
        if child is not None:
            child.kill()
            child.wait()


#: A 2-worker loky dispatch whose first worker start is cut short by an interrupt right after the fork
#: (before the worker's pickled set-up is written to it; what a SIGINT 15-20 ms in does 1 time in 20).
LOKY_START_CUT = r"""
import sys, time
from joblib import delayed
from joblib.externals.loky.backend import fork_exec as fe
from panelflutter_cli.interrupt import caused_by_interrupt
from panelflutter_cli.stages.parallel import dispatch_calls
fork = fe.fork_exec
def cut(*args, **kwargs):
    pid = fork(*args, **kwargs)
    sys.stderr.write(f"forked {pid}\n")
    raise KeyboardInterrupt
fe.fork_exec = cut
try:
    for _ in dispatch_calls((delayed(time.sleep)(0.1) for _ in range(4)), 2, "loky", None):
        pass
except BaseException as exc:
    assert caused_by_interrupt(exc), repr(exc)
print("last line", flush=True)
"""


def test_a_worker_whose_start_an_interrupt_cut_short_prints_nothing():
    """A worker forked but not yet sent its set-up outlives the interrupted process and, reading a
    truncated pipe, printed loky's "failed with traceback ... EOFError" on the stdout it shares (after
    an interrupted ``sweep-yaw --jobs 2``'s ``--json`` line, in CI). The dispatch kills it: the
    process's own last line stays the last, and no traceback. The pipes are read to their end, so
    a worker still holding them is waited for."""
    p = subprocess.run([sys.executable, "-c", LOKY_START_CUT], capture_output=True, text=True, timeout=120)
    assert "forked" in p.stderr, p.stderr  # the start was cut (the hook into loky still applies)
    assert p.stdout == "last line\n", p.stdout
    assert "Traceback" not in p.stderr, p.stderr


#: A ``flutter`` entry whose command is a library call that swallows the first KeyboardInterrupt and
#: then works on for 20 s (what an interrupted ``sweep-yaw --jobs 1`` looked like once in CI: exit 0
#: 33.9 s after the SIGINT).
SWALLOWING_RUN = r"""
import os, signal, sys, threading, time
import click
from panelflutter_cli.cli import entry, main as cli_main

@click.command()
@click.option("--json", "json_out", is_flag=True)
def swallow(json_out):
    t0 = time.monotonic()
    try:
        time.sleep(20)
    except KeyboardInterrupt:
        sys.stderr.write(f"swallowed at {time.monotonic() - t0:.2f} s\n")
    time.sleep(20)            # the run goes on, unaware

cli_main.cli = swallow
cli_main.load_subcommand = lambda name: None
threading.Timer(0.3, os.kill, (os.getpid(), getattr(signal, sys.argv[1]))).start()
t0 = time.monotonic()
code = entry.main(["--json"])
sys.stderr.write(f"ended {time.monotonic() - t0:.2f} s\n")
sys.exit(code)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_swallowed_interrupt_is_sent_again_and_ends_the_run(sig):
    """A signal whose KeyboardInterrupt a library swallows is sent again by the watchdog
    (:data:`panelflutter_cli.cli.entry.REDELIVER_S` later) until the run ends: exit 130, one JSON line,
    within REDELIVER_S + 3 s of the signal (measured 3.5 s; without the watchdog the run ends 0 after 20.3 s)."""
    from panelflutter_cli.cli.entry import REDELIVER_S

    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", SWALLOWING_RUN, sig], capture_output=True, text=True, timeout=120,
                       preexec_fn=_dispositions(signal.SIG_DFL))
    wall = time.monotonic() - t0
    assert "swallowed" in p.stderr, p.stderr       # the first one was swallowed
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert json.loads(p.stdout.strip().splitlines()[-1]) == {"error": "interrupted", "exit_code": 130}
    assert "Traceback" not in p.stderr, p.stderr
    assert wall < REDELIVER_S + 3.0 + 5.0, (wall, p.stderr)  # + the interpreter's start-up and imports


def test_a_helper_thread_failing_after_an_interrupt_is_not_printed(monkeypatch, capsys):
    """loky's ExecutorManagerThread can fail (``KeyError`` on a work item the interrupt's abort removed)
    while the run unwinds: dropped once a signal arrived, printed otherwise."""
    from panelflutter_cli import interrupt
    from panelflutter_cli.cli import entry

    def fail():
        raise KeyError(1)

    monkeypatch.setattr(interrupt, "_INTERRUPTED", [False])  # an earlier test of this process may have ended on one
    for signalled, printed in ((True, False), (False, True)):
        monkeypatch.setattr(entry, "_SIGNALLED", [signalled])
        monkeypatch.setattr(threading, "excepthook", entry._thread_exception)
        t = threading.Thread(target=fail, name="ExecutorManagerThread")
        t.start()
        t.join()
        err = capsys.readouterr().err
        assert ("KeyError" in err) is printed, err


def test_finaliser_noise_after_an_interrupt_is_dropped(monkeypatch, capsys):
    """A finaliser of an object the interrupt left half-built fails at exit (seen in CI: llvmlite's
    ObjectRef.__del__, AttributeError, after "interrupted"): dropped once the run ends on an interrupt,
    printed otherwise."""
    from panelflutter_cli import interrupt
    from panelflutter_cli.cli import entry

    class Info:
        exc_type, exc_value, exc_traceback, err_msg, object = AttributeError, AttributeError("x"), None, None, None

    printed = []
    monkeypatch.setattr(sys, "__unraisablehook__", lambda info: printed.append(info))
    monkeypatch.setattr(entry, "_SIGNALLED", [False])
    monkeypatch.setattr(interrupt, "_INTERRUPTED", [True])
    entry._unraisable(Info())
    assert printed == []
    interrupt._INTERRUPTED[0] = False
    entry._unraisable(Info())
    assert len(printed) == 1
