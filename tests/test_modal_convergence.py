"""Paper Fig. 3: lambda at W_max/h = 1 changes by less than 1 % from the lowest 16 to the lowest 25 modes.

The square sets (1,1)..(4,4) -> (5,5) change by 4.7 % at yaw 0 (they lack the x-modes (5,1), (6,1)
that the yaw-0 LCO needs); the claim holds for the lowest-N family, which is what is tested here
(12 x 12 mesh, c_a = 0.01, harmonic balance with 3 harmonics).
"""
import pytest

from conftest import CONFIGS
from panelflutter_cli.case import load_case
from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.rom.build import build_modal_model


def lam_at_1(count, yaw):
    case = load_case(CONFIGS / "isotropic_square.yaml", ["modes.mn_max=null", f"modes.count={count}"])
    model, _ = build_modal_model(case)
    (p,), _ = lco_curve(model, yaw, 0.01, [1.0], harmonics=3)
    assert p.converged
    return p.lam


@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_lowest_16_modes_converged_within_1_percent(yaw):
    l16, l25 = lam_at_1(16, yaw), lam_at_1(25, yaw)
    assert abs(l25 - l16) / l16 < 0.01          # paper Fig. 3; measured 0.93 % (0 deg), 0.91 % (45 deg)
