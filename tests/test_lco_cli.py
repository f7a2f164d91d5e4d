"""CLI ``flutter lco``: table and --json on a small real model, cache reuse, bad input exits 2."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from conftest import CONFIGS
from panelflutter_cli.cli.main import cli

SMALL = ["--set", "mesh.nx=8", "--set", "mesh.ny=4", "--set", "modes.mn_max=[4,1]", "--set", "modes.count=4",
         "--set", "aero.ca=0.1"]


def invoke(tmp_path, *extra):
    args = ["lco", str(CONFIGS / "isotropic_square.yaml"), "--cache-dir", str(tmp_path), *SMALL, *extra]
    return CliRunner().invoke(cli, args)


def test_table_then_json_cached(tmp_path):
    r = invoke(tmp_path, "--set", "lco.amplitudes=[0.5,1.0]")
    assert r.exit_code == 0, r.output
    assert "lambda_cr =" in r.output and "W/h lum-ntf" in r.output and "computed" in r.output
    r2 = invoke(tmp_path, "--set", "lco.amplitudes=[0.5,1.0]", "--json")
    assert r2.exit_code == 0, r2.output
    d = json.loads(r2.stdout)
    assert d["cached"] is True and d["method"] == "lum-ntf"
    assert d["curve"]["wmax_over_h"] == pytest.approx([0.5, 1.0], rel=1e-8)
    lam = d["curve"]["lambda"]
    assert d["lambda_cr"] < lam[0] < lam[1]
    # the table printed the same numbers
    assert f"{lam[1]:10.2f}" in r.output


def test_both_methods_agree(tmp_path):
    r = invoke(tmp_path, "--set", "lco.amplitudes=[0.6]", "--set", "lco.method=both", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["curve_time"]["wmax_over_h"][0] == pytest.approx(d["curve"]["wmax_over_h"][0], rel=0.01)


def test_lambda_below_flutter_gives_zero(tmp_path):
    r = invoke(tmp_path, "--set", "lco.lambda=[100.0]", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["lambda_cr"] > 100.0 and d["curve"]["wmax_over_h"] == [0.0]


@pytest.mark.parametrize("override, key", [
    ("lco.amplitudes=[-0.1]", "lco.amplitudes"),
    ("lco.lambda=[]", "lco.lambda"),
    ("lco.method=foo", "lco.method"),
])
def test_bad_requests_exit_2_naming_the_key(tmp_path, override, key):
    r = invoke(tmp_path, "--set", override)
    assert r.exit_code == 2, r.output
    assert key in r.output and "Traceback" not in r.output
