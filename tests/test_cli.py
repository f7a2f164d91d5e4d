"""CLI: exit codes and messages for bad input, --json output, cache reuse (fake modal builder)."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from conftest import CONFIGS
from panelflutter_cli.cli.main import cli
from panelflutter_cli.errors import NumericalError


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_help_documents_exit_codes():
    r = invoke("--help")
    assert r.exit_code == 0
    for code in ("0    success", "1    numerical failure", "2    bad input", "130  interrupted"):
        assert code in r.output
    assert "build-modal" in r.output
    sub = invoke("build-modal", "--help")
    for opt in ("--set", "--json", "--cache-dir", "--no-cache"):
        assert opt in sub.output


@pytest.mark.parametrize("overrides, dotted", [
    (["panel.layers.0.thickness=0"], "panel.layers.0.thickness"),
    (["materials.aluminum.nu=0.6"], "materials.aluminum.nu"),
    (["panel.layers.0.angle_deg=abc"], "panel.layers.0.angle_deg"),
    (["mesh.nx=1"], "mesh.nx"),
    (["piezo.patches=[{name: p, cells: [144]}]"], "piezo.patches.0.cells"),
    (["modes.colour=2"], "modes.colour"),
    (["mesh.nx"], "malformed override 'mesh.nx'"),
])
def test_bad_input_exits_2_naming_the_key(tmp_path, fake_builder, overrides, dotted):
    args = ["build-modal", CONFIGS / "isotropic_square.yaml", "--cache-dir", tmp_path]
    for o in overrides:
        args += ["--set", o]
    r = invoke(*args)
    assert r.exit_code == 2, r.output
    assert dotted in r.output
    assert "Traceback" not in r.output and not fake_builder


def test_missing_case_file_exits_2(tmp_path):
    r = invoke("build-modal", tmp_path / "nope.yaml")
    assert r.exit_code == 2 and "not found" in r.output


def test_unusable_cache_dir_exits_2(tmp_path, fake_builder):
    (tmp_path / "f").write_text("")
    r = invoke("build-modal", CONFIGS / "isotropic_square.yaml", "--cache-dir", tmp_path / "f" / "c")
    assert r.exit_code == 2 and "cache directory" in r.output


def test_json_output_and_cache_hit(tmp_path, fake_builder):
    args = ["build-modal", CONFIGS / "isotropic_square_piezo.yaml", "--cache-dir", tmp_path, "--json"]
    first = invoke(*args)
    assert first.exit_code == 0, first.output
    s1 = json.loads(first.stdout)
    assert s1["cached"] is False and s1["n_modes"] == 4 and len(s1["frequencies_hz"]) == 4
    assert set(s1) >= {"artifact", "cached", "n_modes", "frequencies_hz", "mn", "D110", "omega0", "wall_s"}
    second = json.loads(invoke(*args).stdout)
    assert second["cached"] is True and second["artifact"] == s1["artifact"]
    assert second["frequencies_hz"] == s1["frequencies_hz"] and len(fake_builder) == 1
    # an aero change keeps the modal key; a mesh change does not
    assert json.loads(invoke(*args, "--set", "aero.lambda=400").stdout)["cached"] is True
    assert json.loads(invoke(*args, "--set", "mesh.nx=8").stdout)["cached"] is False
    assert len(fake_builder) == 2


def test_no_cache_and_human_table(tmp_path, fake_builder):
    r = invoke("build-modal", CONFIGS / "isotropic_square.yaml", "--cache-dir", tmp_path / "c", "--no-cache")
    assert r.exit_code == 0, r.output
    assert "f [Hz]" in r.stdout and "D110" in r.stdout and "built" in r.stdout
    assert not (tmp_path / "c").exists()


def test_numerical_error_and_interrupt_exit_codes(tmp_path, fake_builder, monkeypatch):
    from panelflutter_cli.stages import modal as mb  # holds the fake builder

    def fail(case):
        raise NumericalError("eigensolver did not converge")

    monkeypatch.setattr(mb, "build_modal", fail)
    r = invoke("build-modal", CONFIGS / "isotropic_square.yaml", "--no-cache")
    assert r.exit_code == 1 and "did not converge" in r.output and "Traceback" not in r.output

    def interrupt(case):
        raise KeyboardInterrupt

    monkeypatch.setattr(mb, "build_modal", interrupt)
    assert invoke("build-modal", CONFIGS / "isotropic_square.yaml", "--no-cache").exit_code == 130
