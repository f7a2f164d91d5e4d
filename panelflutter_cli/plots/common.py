"""Saving figures."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt


def save_figure(fig, path, dpi: int = 120, format: str | None = None) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix unless given, tight bounding box) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    dpi : int
        Resolution [dots per inch].
    format : str, optional
        File format (``"png"``, ...) when the suffix does not say it (a temporary file).

    Returns
    -------
    Path
    """
    path = Path(path)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format=format)
    plt.close(fig)
    return path


#: Axis labels shared by every figure (mathtext), so that one quantity reads alike everywhere.
W_H = r"$W_{max}/h$"
LAMBDA = r"$\lambda$"
LAMBDA_CR = r"$\lambda_{cr}$"
LAMBDA_MAX = r"$\lambda_{max}$"
LAMBDA_RATIO = r"$\lambda/\lambda_{cr}$"
DT_RATIO = r"$\Delta T/\Delta T_{cr}$"
YAW = "flow yaw [deg]"
TIME = r"$t$ [s]"
VOLTAGE = r"$V$ [V]"
FREQ = r"$f$ [Hz]"


def case_title(case, text: str = "") -> str:
    """A figure title that names its case(s): ``"case: text"`` (``text`` alone without a case).

    Parameters
    ----------
    case : str or sequence of str or None
        Case name(s) (the ``name`` of the case file; an artifact's ``case_name`` attribute).
    text : str
    """
    names = [case] if isinstance(case, str) else list(case or ())
    names = [n for n in names if n]
    if not names:
        return text
    return f"{', '.join(names)}: {text}" if text else ", ".join(names)
