"""Every matplotlib drawing of the project (the CLI and the paper studies call these).

Figures are drawn for files only, so the non-interactive Agg backend is selected on import.

* :mod:`~panelflutter_cli.plots.common`: saving a figure;
* :mod:`~panelflutter_cli.plots.placement`: NFCG / NKFEG heat maps (``flutter place``, Figs. 6, 9);
* :mod:`~panelflutter_cli.plots.lco`: LCO amplitude curves and modal convergence (Figs. 1, 3, 4);
* :mod:`~panelflutter_cli.plots.modes`: flutter deflection shapes (Fig. 5);
* :mod:`~panelflutter_cli.plots.control`: closed-loop histories and lambda_max (Figs. 7, 8, 10).

Each figure function takes the result of the study (or stage) it draws and returns the
``matplotlib.figure.Figure``; :func:`~panelflutter_cli.plots.common.save_figure` writes it.
"""
import matplotlib

matplotlib.use("Agg")
