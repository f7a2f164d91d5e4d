"""An interrupted lambda_max search keeps its finished points and resumes to the same result."""
import json

import pytest
from click.testing import CliRunner

from panelflutter_cli.stages import lambda_max as lambda_max_stage
from panelflutter_cli.cli.main import cli

from conftest import CONFIGS

CASE = str(CONFIGS / "isotropic_piezo_le_te.yaml")
TINY = ["--set", "mesh.nx=6", "--set", "mesh.ny=6", "--set", "modes.count=4", "--set", "modes.mn_max=[2,2]",
        "--set", "piezo.patches=[{name: LE, cells: [6, 12, 18, 24]}, {name: TE, cells: [11, 17, 23, 29]}]",
        "--set", "simulation.duration=0.2", "--set", "simulation.control_on=0.02",
        "--set", "simulation.wmax_tol=0.01", "--set", "control.controller=lqr-ekf",
        "--set", "simulation.search_lambda=[390, 700]", "--set", "simulation.search_tol=40"]


def _run(tmp_path, cache):
    return CliRunner().invoke(cli, ["simulate", CASE, *TINY, "--find-lambda-max", "--json", "--cache-dir", str(cache)])


def test_interrupted_search_resumes_with_the_same_result(tmp_path, monkeypatch):
    ref = _run(tmp_path, tmp_path / "ref")
    assert ref.exit_code == 0, ref.output
    ref = json.loads(ref.stdout.strip().splitlines()[-1])
    n_points = len(list((tmp_path / "ref").glob("lambda_max_point-*.h5")))
    assert n_points >= 4

    real = lambda_max_stage.evaluate     # one call per evaluated lambda (all its runs)
    calls = {"n": 0}

    def interrupt_after_two(*a, **k):
        calls["n"] += 1
        if calls["n"] > 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(lambda_max_stage, "evaluate", interrupt_after_two)
    cut = _run(tmp_path, tmp_path / "cut")
    assert cut.exit_code == 130
    kept = list((tmp_path / "cut").glob("lambda_max_point-*.h5"))
    assert len(kept) == 2                       # the two finished points survive the interrupt

    counted = {"n": 0}

    def counting(*a, **k):
        counted["n"] += 1
        return real(*a, **k)

    monkeypatch.setattr(lambda_max_stage, "evaluate", counting)
    again = _run(tmp_path, tmp_path / "cut")
    assert again.exit_code == 0, again.output
    again = json.loads(again.stdout.strip().splitlines()[-1])
    assert counted["n"] == n_points - 2         # only the missing points were evaluated
    for k in ("lambda_max", "bracket", "monotone_ok"):
        assert again[k] == ref[k]
