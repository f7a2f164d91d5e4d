"""``make reproduce`` and the pages of its numbers: every study draws its figure, the generated blocks of the
docs and the README are the rendering of the committed full-run summary, and the regression recipe of
``docs/regression.md`` catches a change of lambda.

The quick reproduction (``studies/run_all.py --all --quick``, ``make reproduce-quick``: all studies,
private cache and output folder) runs once per test session (``quick_reproduction`` in ``tests/conftest.py``, shared with
``tests/test_regression.py``; about 2 min on 2 cores).
"""
from __future__ import annotations

import importlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
REGRESSION_PAGE = REPO / "docs" / "regression.md"
#: the studies that draw figures in a quick run, one PNG each (paper Figs. 1, 3-10, the lambda_max study,
#: piston_theory_order, continuation_panels, the heated-panel studies thermal_regions and thermal_composite, the three robust_*
#: studies; the full run adds
#: lqg_gap, which has no quick mode)
FIGURE_STUDIES = {"fig01_lco_validation", "fig03_modal_convergence", "fig04_yaw_lco", "fig05_flutter_shapes",
                  "fig06_placement_isotropic", "fig07_lqg_vs_ekf", "fig08_lambda_max_isotropic",
                  "fig09_placement_composite", "fig10_lambda_max_composite", "lambda_max_isotropic",
                  "piston_theory_order", "continuation_panels", "thermal_regions", "thermal_composite",
                  "robust_estimator", "robust_mc", "robust_schedule", "layout_lete", "layout_grouped", "layout_composite",
                  "potential_flow_mach"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: smallest file size of a real figure: the quick figures measured 32-244 kB; an empty 5 x 3.6 in
#: canvas with axes and labels at 120 dpi is about 12 kB
MIN_PNG_BYTES = 20_000


@pytest.fixture
def quick_run(quick_reproduction):
    """The session's quick reproduction (``tests/conftest.py``): (exit status, out dir, summary)."""
    return quick_reproduction


def test_quick_reproduction_succeeds(quick_run):
    rc, _, summary = quick_run
    errors = {r["study"]: r.get("error") for r in summary["studies"] if not r["ok"]}
    assert rc == 0 and not errors and not summary["failed"], f"studies failed: {errors}"
    names = {p.stem for p in importlib.import_module("studies.run_all").discover()}
    assert {r["study"] for r in summary["studies"]} == names


def test_every_study_writes_its_json(quick_run):
    _, out, summary = quick_run
    for r in summary["studies"]:
        if r.get("skipped"):          # HAS_QUICK = False: a full-model diagnostic, not run quick
            continue
        files = [p for p in out.glob(f"{r['study']}*.json")]
        assert files, f"{r['study']} wrote no JSON into {out}"
        for p in files:
            assert isinstance(json.loads(p.read_text()), dict)


def test_every_figure_is_a_png_image(quick_run):
    _, out, summary = quick_run
    drawn = {r["study"]: r["figures"] for r in summary["studies"] if r["figures"]}
    assert set(drawn) == FIGURE_STUDIES, f"figures missing for {FIGURE_STUDIES - set(drawn)}"
    for study, files in drawn.items():
        assert files and all(f.startswith(study) for f in files), (study, files)
        for name in files:                     # potential_flow_mach draws two: the boundary and the LCO
            _assert_drawn_png(out / name)


def _assert_drawn_png(path) -> None:
    """A PNG of a drawn figure (not blank, not almost all white)."""
    import matplotlib.image as mpimg

    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert len(data) > MIN_PNG_BYTES, f"{path}: {len(data)} bytes"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300, (path, img.shape)
    rgb = img[..., :3].reshape(-1, 3)
    # a drawn figure: more than a handful of distinct colours and a good share of non-white pixels
    # (colours rounded to 0.01 per channel, counted as one integer code each: np.unique over rows is 30 x slower)
    codes = np.round(rgb * 100).astype(np.int64) @ np.array([101 * 101, 101, 1])
    assert np.unique(codes).size > 20, f"{path} looks blank"
    assert np.mean(rgb.min(axis=1) < 0.9) > 0.02, f"{path} is almost all white"


def test_plot_failures_and_missing_figures_are_reported(tmp_path, monkeypatch):
    """A study whose plot raises, or whose plot writes nothing, fails the run (exit 1) by name."""
    run_all = importlib.import_module("studies.run_all")
    common = importlib.import_module("studies.common")
    monkeypatch.setattr(common, "OUT", tmp_path / "out")
    bad = tmp_path / "fig98_plot_raises.py"
    bad.write_text("def main(quick=False):\n    return {'summary': [('x', 1.0, None)]}\n"
                   "def plot(res):\n    raise ValueError('no axes')\n")
    silent = tmp_path / "fig97_plot_silent.py"
    silent.write_text("def main(quick=False):\n    return {'summary': []}\ndef plot(res):\n    pass\n")
    records, failed = run_all.run([bad, silent], quick=True)
    assert failed == ["fig98_plot_raises", "fig97_plot_silent"]
    assert records[0]["error"].startswith("plot: ValueError") and records[0]["summary"] == [["x", 1.0, None]]
    assert "wrote no PNG" in records[1]["error"]


# --------------------------------------------------------------------------------------------------
# blocks of the docs and the README generated from the summary


def test_generated_blocks_are_the_rendering_of_summary_full():
    """Every page's generated blocks equal the rendering of the committed full-run summary, and every block
    is on some page."""
    rt = importlib.import_module("studies.readme_tables")
    assert rt.SUMMARY_FULL.exists(), (
        "studies/summary_full.json is missing: the results are not from a run yet; run `make reproduce-all` "
        "and `make results` (it writes the file and the blocks) and commit both")
    data = json.loads(rt.SUMMARY_FULL.read_text())
    assert data["quick"] is False and not data["failed"] and not data.get("filters")
    blocks = rt.render(data, strict=True)
    assert {n for names in rt.PAGES.values() for n in names} == set(blocks) == set(rt.BLOCKS)
    for page, names in rt.PAGES.items():
        text = page.read_text()
        for name in names:
            assert rt.current(text, name) == blocks[name], f"{page.name} block {name!r} is not the rendering of {rt.SUMMARY_FULL}"


def test_readme_headline_rows_are_rows_of_the_results_table():
    """The README's headline table shows rows of the docs' results table, each of them found."""
    rt = importlib.import_module("studies.readme_tables")
    blocks = rt.render(json.loads(rt.SUMMARY_FULL.read_text()), strict=True)
    rows = [ln for ln in blocks["headline"].splitlines() if ln.startswith("| ") and not ln.startswith("| quantity")]
    assert len(rows) == len(rt.HEADLINE)
    for ln in rows:
        assert any(r.startswith(ln[:-2]) for r in blocks["results"].splitlines()), ln


#: quantities of the full run that the quick run does not compute (fewer yaws, fewer modes)
QUICK_GAPS = re.compile(r"yaw (15|30|60|75)\b|Fig4b composite_rect yaw 45|Fig4b yaw 45|at 90 deg|lowest (16|25) modes"
                        r"|16 -> 25 modes|6 x-modes|^lqg_gap:|^closed_loop_damping:|grouped frame|one row off symmetry")


def test_rendering_reads_the_summary(quick_run, tmp_path):
    """The generator takes its numbers from the summary: values of the quick run appear in the blocks,
    a changed value changes the block, and splicing rewrites only the text between the markers."""
    rt = importlib.import_module("studies.readme_tables")
    _, out, summary = quick_run
    blocks = rt.render(summary, strict=False)
    s = rt.Summary(summary)
    pz = s.ours("lambda_max_isotropic", "lambda_cr with PZT5A only in the LE/TE cells (aluminium D110)")
    assert f"| lambda_cr with PZT5A only in the LE/TE patch cells (lambda in the aluminium D110) | {pz:.1f} |" \
        in blocks["results"]
    tip = s.ours("table2_bimorph", "bimorph w(10 cm) [1e-7 m]")
    assert f"| {tip:.3f} |" in blocks["results"]
    with pytest.raises(KeyError, match="summary lacks"):      # a quick run lacks full-run quantities
        rt.render(summary, strict=True)
    # ... but only those of the yaws and mode sets that quick mode leaves out: a summary row the README
    # names and that was renamed shows up here, before the full run
    s = rt.Summary(summary)
    rt.render_results(s)
    renamed = [m for m in s.missing if not QUICK_GAPS.search(m)]
    assert not renamed, f"README quantities absent from the quick summary (renamed?): {renamed}"
    changed = json.loads(json.dumps(summary))
    for r in changed["studies"]:
        for row in r["summary"]:
            if r["study"] == "lambda_max_isotropic" and row[0] == "lambda_cr with PZT5A only in the LE/TE cells (aluminium D110)":
                row[1] = 123.45
    assert "| lambda_cr with PZT5A only in the LE/TE patch cells (lambda in the aluminium D110) | 123.5 |" \
        in rt.render(changed, strict=False)["results"]
    # splice into a copy of each page: outside the markers nothing changes; a second splice is a no-op
    copies = {}
    for page, names in rt.PAGES.items():
        text = page.read_text()
        mine = {n: blocks[n] for n in names}
        new = rt.splice(text, mine)
        assert rt.splice(new, mine) == new

        def outside(t):
            for name in names:
                b, e = rt.begin_marker(name), rt.end_marker(name)
                assert t.count(b) == 1 and t.count(e) == 1
                t = t[: t.index(b) + len(b)] + t[t.index(e):]
            return t

        assert outside(new) == outside(text)
        assert all(rt.current(new, name) == blocks[name] for name in names)
        copies[tmp_path / page.name] = names
        (tmp_path / page.name).write_text(text)
    sfile = tmp_path / "summary.json"
    sfile.write_text(json.dumps(summary))
    assert rt.update_pages(sfile, copies, strict=False) is True
    assert rt.update_pages(sfile, copies, strict=False) is False
    with pytest.raises(ValueError, match="markers"):
        rt.splice("no markers here", blocks)


def test_runs_write_only_their_folder_and_results_commits_the_last_full_run(tmp_path, monkeypatch):
    """A reproduction (any target) writes its summary and timing record into its output folder only;
    ``--results`` copies the last complete full run to summary_full.json, merges the timing records and
    rewrites the generated blocks; an incomplete run is refused (studies stubbed, committed files copies)."""
    run_all = importlib.import_module("studies.run_all")
    rt = importlib.import_module("studies.readme_tables")
    common = importlib.import_module("studies.common")
    full, timings = tmp_path / "summary_full.json", tmp_path / "timings.json"
    monkeypatch.setattr(run_all, "SUMMARY_FULL", full)
    monkeypatch.setattr(run_all, "TIMINGS", timings)
    monkeypatch.setattr(run_all, "discover", lambda filters=(), all_studies=True: [])
    monkeypatch.setenv("FLUTTER_CACHE_DIR", str(tmp_path / "cache"))
    out_before = common.OUT
    calls = []
    monkeypatch.setattr(rt, "update_pages", lambda path: calls.append(path) or True)
    out = tmp_path / "out"
    assert run_all.main([f"--out-dir={out}", "--results"]) == 1          # nothing to commit yet
    paper_only = tmp_path / "paper_only"                                  # a `make reproduce` alone: its timing
    assert run_all.main([f"--out-dir={paper_only}"]) == 0                 # record joins, no summary is copied
    assert json.loads((paper_only / "timings.json").read_text())[0]["load_mean"] is not None
    assert run_all.main([f"--out-dir={paper_only}", "--results"]) == 0
    assert not full.exists() and [t["target"] for t in json.loads(timings.read_text())] == ["paper"]
    assert calls == [full]
    calls.clear()
    timings.unlink()
    for argv in (["--all", "--quick"], [], ["--all"], ["--all"]):
        assert run_all.main([f"--out-dir={out}", *argv]) == 0
    assert not full.exists() and not timings.exists() and not calls
    names = sorted(p.name for p in out.iterdir())
    assert names == ["summary-all-quick.json", "summary-all.json", "summary-paper.json", "summary.json", "timings.json"]
    recs = json.loads((out / "timings.json").read_text())
    assert [r["target"] for r in recs] == ["all-quick", "paper", "all", "all"] and recs[0]["cache"] == "cold"
    assert run_all.main([f"--out-dir={out}", "--results"]) == 0
    assert calls == [full] and json.loads(full.read_text())["target"] == "all"
    assert len(json.loads(timings.read_text())) == 4
    assert run_all.main([f"--out-dir={out}", "--results"]) == 0           # the same records: merged once
    assert len(json.loads(timings.read_text())) == 4
    assert run_all.main([f"--out-dir={out}", "--bogus"]) == 2

    def renamed(path):
        raise KeyError("summary lacks quantities the README needs: x")

    monkeypatch.setattr(rt, "update_pages", renamed)             # the blocks cannot be rendered: exit 1
    assert run_all.main([f"--out-dir={out}", "--results"]) == 1
    assert common.OUT == out_before                              # --out-dir does not leak


def test_reproduce_block_renders_the_timing_records():
    """The reproduce block shows each target's last cold and warm run from the timing records."""
    rt = importlib.import_module("studies.readme_tables")
    recs = [{"target": "paper", "cache": "cold", "total_wall_s": 1500.0, "load_at_start": 0.1, "cpus": 2,
             "finished_utc": "2026-12-24 01:00 UTC", "git_commit": "abcdef123", "complete": True,
             "studies": {"fig08": 900.0, "fig10": 400.0, "fig04": 60.0}},
            {"target": "paper", "cache": "warm", "total_wall_s": 45.0, "load_at_start": 3.2, "cpus": 2,
             "finished_utc": "2026-12-24 02:00 UTC", "git_commit": "abcdef123", "complete": True, "studies": {}}]
    text = rt.render_reproduce({}, recs)
    row = next(ln for ln in text.splitlines() if ln.startswith("| `make reproduce` |"))
    assert "25.0 min (idle, 2 cores, 2026-12-24, abcdef1, over its 20 min budget)" in row
    assert "0.8 min (load 3.2 at start" in row and "fig08 900 s, fig10 400 s, fig04 60 s" in row
    assert "not measured yet" in next(ln for ln in text.splitlines() if "reproduce-quick" in ln)
    # a later cold run beside other work (mean load 4.2 > 1.5 x 2 cores) goes in its own column: the
    # cold-cache cell and the slowest studies stay those of the run alone; a run at mean load 2.9 is alone
    busy = dict(recs[0], total_wall_s=3000.0, load_mean=4.2, studies={"fig08": 2000.0})
    alone = dict(recs[0], total_wall_s=1140.0, load_mean=2.9, studies={"fig10": 500.0})
    assert rt.loaded(busy) and not rt.loaded(alone) and not rt.loaded(recs[0])
    row = next(ln for ln in rt.render_reproduce({}, recs + [busy]).splitlines() if ln.startswith("| `make reproduce` |"))
    cells = [c.strip() for c in row.split("|")]
    assert cells[3].startswith("25.0 min (idle") and cells[5].startswith("50.0 min (mean load 4.2, 2 cores")
    assert cells[6] == "fig08 900 s, fig10 400 s, fig04 60 s"
    row = next(ln for ln in rt.render_reproduce({}, recs + [busy, alone]).splitlines()
               if ln.startswith("| `make reproduce` |"))
    assert "19.0 min (mean load 2.9, 2 cores" in row and "fig10 500 s |" in row


# --------------------------------------------------------------------------------------------------
# the regression recipe of docs/regression.md


def recipe_lines() -> list[str]:
    """Shell commands of the ```sh block in section "Your own cases" of docs/regression.md (continuations joined)."""
    text = REGRESSION_PAGE.read_text()
    sec = text[text.index("## Your own cases"):]
    block = re.search(r"```sh\n(.*?)```", sec, re.S).group(1)
    return [ln for ln in block.replace("\\\n", "").splitlines() if ln.strip()]


SMALL_CASE = """\
panel:
  a: 0.305
  b: 0.305
  boundary: simply-supported
  layers:
    - {{material: aluminum, thickness: 1.27e-3}}
mesh: {{nx: 6, ny: 6}}
modes: {{count: 4, mn_max: [2, 2]}}
aero: {{yaw_deg: 0.0, lambda: 0.0, ca: 0.01}}
damping: {{modal_zeta: {zeta}}}
lco: {{amplitudes: [0.3, 0.6]}}
"""


def test_regression_recipe_fails_when_lambda_changes(tmp_path):
    """The recipe passes on an unchanged case and exits non-zero once lambda moves (structural damping
    0 -> 0.01 at the same amplitudes: lambda moves by ~1 %, W/h stays the requested amplitude, which is
    all that the recipe compared before)."""
    lines = recipe_lines()
    assert len(lines) == 2 and "expected.json" in lines[0] and "'lambda'" in lines[1]
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "FLUTTER_CACHE_DIR": str(tmp_path / "cache")}
    assert shutil.which("flutter", path=env["PATH"]) and shutil.which("python", path=env["PATH"])

    def sh(line):
        return subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)

    case = tmp_path / "my_case.yaml"
    case.write_text(SMALL_CASE.format(zeta=0.0))
    r = sh(lines[0])
    assert r.returncode == 0, r.stderr
    expected = json.loads((tmp_path / "expected.json").read_text())["curve"]
    assert expected["wmax_over_h"] == pytest.approx([0.3, 0.6], rel=1e-9) and all(expected["lambda"])
    r = sh(lines[1])
    assert r.returncode == 0, r.stderr                            # unchanged case: passes
    case.write_text(SMALL_CASE.format(zeta=0.01))
    r = sh(lines[1])
    assert r.returncode != 0 and "lambda moved" in r.stderr, (r.returncode, r.stderr)
    # the quantity that moved, and the one the old recipe compared
    got = json.loads(sh("flutter lco my_case.yaml --json").stdout)["curve"]
    moved = max(abs(g / e - 1) for g, e in zip(got["lambda"], expected["lambda"]))
    assert moved > 1e-3 and got["wmax_over_h"] == pytest.approx(expected["wmax_over_h"], rel=1e-9)


# --------------------------------------------------------------------------------------------------
# the scheduler of studies/run_all.py: one-core studies side by side, the others alone

_TIMED = ("import time\n{marker}\ndef main(quick=False):\n    t0 = time.time()\n    time.sleep({sleep})\n"
          "    {fail}return {{'summary': [('t0', t0, None), ('t1', time.time(), None)]}}\n")


def _timed_study(d: Path, name: str, cores=None, sleep: float = 1.5, fail: bool = False) -> Path:
    p = d / f"{name}.py"
    p.write_text(_TIMED.format(marker=f"CORES = {cores}" if cores else "", sleep=sleep,
                               fail="raise RuntimeError('broken study')\n    " if fail else ""))
    return p


def test_one_core_studies_run_side_by_side_and_the_others_alone(tmp_path, monkeypatch):
    """With 2 slots two ``CORES = 1`` studies overlap in time, a study without the mark runs alone, the
    records come back in the given order, and a study that raises in its child is reported by name."""
    run_all = importlib.import_module("studies.run_all")
    common = importlib.import_module("studies.common")
    monkeypatch.setattr(common, "OUT", tmp_path / "out")
    a, b = _timed_study(tmp_path, "fig91_one_a", 1), _timed_study(tmp_path, "fig92_one_b", 1)
    c = _timed_study(tmp_path, "fig93_all_cores", None, sleep=0.5)
    bad = _timed_study(tmp_path, "fig94_broken", 1, sleep=0.1, fail=True)
    records, failed = run_all.run([a, c, b, bad], quick=True, slots=2)
    assert [r["study"] for r in records] == ["fig91_one_a", "fig93_all_cores", "fig92_one_b", "fig94_broken"]
    assert failed == ["fig94_broken"] and "broken study" in records[3]["error"]
    span = {r["study"]: (r["summary"][0][1], r["summary"][1][1]) for r in records[:3]}
    (a0, a1), (b0, b1), (c0, c1) = span["fig91_one_a"], span["fig92_one_b"], span["fig93_all_cores"]
    assert max(a0, b0) < min(a1, b1), "the two one-core studies did not run side by side"
    assert c0 >= max(a1, b1) or c1 <= min(a0, b0), "the all-cores study ran beside another one"


def _processes_with(arg: str) -> list[int]:
    """Pids of the live processes with ``arg`` among their command-line arguments (Linux /proc)."""
    pids = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if arg in d.joinpath("cmdline").read_bytes().decode(errors="replace").split("\0"):
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc to find the study processes")
def test_a_terminated_reproduction_ends_its_studies_and_exits_130(tmp_path):
    """SIGTERM to ``run_all.py`` while two studies run: exit status 130, no study process left, no
    half-written file in the output folder."""
    a = _timed_study(tmp_path, "fig91_one_a", 1, sleep=60)
    b = _timed_study(tmp_path, "fig92_one_b", 1, sleep=60)
    out = tmp_path / "out"
    code = ("import sys; from pathlib import Path; sys.path.insert(0, sys.argv[1])\n"
            "from studies import run_all\n"
            "run_all.discover = lambda filters=(), all_studies=True: [Path(sys.argv[2]), Path(sys.argv[3])]\n"
            "sys.exit(run_all.main(['--quick', '--out-dir=' + sys.argv[4]]))\n")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-c", code, str(REPO), str(a), str(b), str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: __import__("signal").signal(__import__("signal").SIGINT,
                                                                          __import__("signal").SIG_DFL))
    seen = []
    for line in proc.stdout:                       # both studies started
        seen.append(line)
        if sum(" ..." in ln for ln in seen) == 2:
            break
    children = _processes_with(f"--one={a}")
    proc.terminate()
    rest, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, "".join(seen) + rest
    assert "interrupted" in rest
    assert children, "the study processes were not found while running"
    left = _processes_with(f"--one={a}") + _processes_with(f"--one={b}")
    assert not left, f"study processes left running: {left}"
    assert not list(out.glob(".*.tmp")), "a half-written file was left in the output folder"
