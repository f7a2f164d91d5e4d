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


def test_suppression_maps_one_axes_per_configuration_and_a_colour_per_outcome():
    """A map per configuration beside the lambda_max curve; every outcome class has its own colour,
    an unknown one is still drawn (grey) and an empty yaw is skipped."""
    from matplotlib.colors import to_rgba

    from panelflutter_cli.plots.suppression import OUTCOME_STYLE, suppression_maps

    assert len({c for c, _ in OUTCOME_STYLE.values()}) == len(OUTCOME_STYLE)
    maps = {"opt0": [{"lambda": [500.0, 600.0, 700.0], "outcome": ["suppressed", "decaying slowly", "not suppressed"]},
                     None],
            "grouped": [{"lambda": [500.0], "outcome": ["no design"]}, {"lambda": [500.0], "outcome": ["odd"]}]}
    drawn = []
    fig = suppression_maps([0.0, 45.0], maps, scale=500.0, lambda_max={"opt0": [600.0, np.nan]},
                           curve=lambda ax: drawn.append(ax))
    assert len(fig.axes) == 3 and drawn == [fig.axes[0]]
    colours = [to_rgba(c) for ax in fig.axes[1:] for coll in ax.collections for c in coll.get_facecolors()]
    assert to_rgba(OUTCOME_STYLE["decaying slowly"][0]) in colours and to_rgba("lightgray") in colours
    ys = sorted(float(y) for coll in fig.axes[1].collections for _, y in coll.get_offsets())
    assert ys == [1.0, 1.2, 1.4]
    plt.close(fig)
