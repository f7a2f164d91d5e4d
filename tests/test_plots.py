"""The plots package: the only drawing code of the package, and the placement PNGs of ``flutter place``."""
from __future__ import annotations

import ast
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np

import panelflutter_cli
from panelflutter_cli.plots.placement import placement_grid, placement_maps

PACKAGE = Path(panelflutter_cli.__file__).resolve().parent


def _imports_matplotlib(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        if any(n == "matplotlib" or n.startswith("matplotlib.") for n in names):
            return True
    return False


def test_only_plots_imports_matplotlib():
    users = {p.relative_to(PACKAGE).parts[0] for p in PACKAGE.rglob("*.py") if _imports_matplotlib(p)}
    assert users == {"plots"}


def test_placement_maps_one_png_per_yaw(tmp_path):
    """File names ``<name>-placement-yaw<yaw:g>.png``; the outlined actuator cell is drawn white."""
    nx, ny = 4, 3
    nf = np.arange(1.0, nx * ny + 1)[None, :].repeat(2, axis=0)
    paths = placement_maps("case", [0.0, 22.5], nf, nf[::-1], [[0], [1]], [[2], [3]], nx, ny, 0.4, 0.3, tmp_path)
    assert [p.name for p in paths] == ["case-placement-yaw0.png", "case-placement-yaw22.5.png"]
    for p in paths:
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[0] > 100 and np.any(np.all(img[..., :3] == 1.0, axis=-1))


def test_placement_grid_columns():
    """One column per yaw plus the grouped configuration; a row per map."""
    nx = ny = 3
    res = {"nx": nx, "ny": ny, "a": 1.0, "b": 1.0, "yaw_deg": [0.0, 90.0],
           "nfcg": [np.ones(9), np.arange(9.0) + 1], "actuator_rect": [[0, 1], [3]],
           "nkfeg": [np.ones(9), np.ones(9)], "sensor_rect": [[8], [7]],
           "grouped": {"patches": [{"name": "0LE", "cells": [0, 1]}, {"name": "90LE", "cells": [3]}]}}
    fig = placement_grid(res)
    grid = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(grid) == 2 * 3 and grid[2].get_title() == "grouped 0-90 deg"
    assert [t.get_text() for t in grid[2].texts] == ["0LE", "90LE"]
    plt.close(fig)
