"""Largest Lyapunov exponent (Benettin) with its error and chaos verdict, on systems with known exponents."""
import numpy as np

from panelflutter_cli.dynamics.lyapunov import benettin
from tests.reference.tangent_rk4 import rk4_tangent

SIGMA, RHO, BETA = 10.0, 28.0, 8.0 / 3.0


def _lorenz(x):
    return np.array([SIGMA * (x[1] - x[0]), x[0] * (RHO - x[2]) - x[1], x[0] * x[1] - BETA * x[2]])


def _lorenz_jac(x):
    return np.array([[-SIGMA, SIGMA, 0.0], [RHO - x[2], -1.0, -x[0]], [x[1], x[0], -BETA]])


def test_lorenz_largest_exponent():
    """Lorenz (sigma 10, rho 28, beta 8/3): lambda_1 = 0.9056 (Sprott, "Chaos and Time-Series Analysis",
    2003, table of Lyapunov exponents; Wolf et al. 1985 give 0.90). Measured over 500 time units after a
    20-unit transient: 0.9084 with error 0.0127 (standard error of 10 window means), so the reference lies
    within the error; the verdict is chaotic."""
    ly = benettin(rk4_tangent(_lorenz, _lorenz_jac, 0.01, 100), np.array([1.0, 1.0, 20.0]), 1.0, 520, 20, 10)
    assert ly.verdict == "chaotic"
    assert abs(ly.exponent - 0.9056) < 2.0 * ly.error
    assert ly.error < 0.03


def test_periodic_orbit_has_zero_exponent():
    """Van der Pol (mu = 1): a stable limit cycle, largest exponent 0. On a periodic orbit the tangent
    vector aligns with the vector field f, so its log-growth after the transient is bounded by
    log(max |f| / min |f|) over the orbit: |lambda_T| <= that / T (the independent bound checked)."""
    mu = 1.0

    def f(x):
        return np.array([x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]])

    def jac(x):
        return np.array([[0.0, 1.0], [-2 * mu * x[0] * x[1] - 1.0, mu * (1 - x[0] ** 2)]])

    ly = benettin(rk4_tangent(f, jac, 0.01, 100), np.array([2.0, 0.0]), 1.0, 520, 20, 10)
    # the orbit's speed range, sampled over two periods on the cycle
    x, speeds = np.array([2.0, 0.0]), []
    step = rk4_tangent(f, jac, 0.01, 1)
    for k in range(5000):
        x, _ = step(x, np.zeros(2))
        if k >= 2000 and k % 2 == 0:
            speeds.append(np.linalg.norm(f(x)))
    bound = np.log(max(speeds) / min(speeds)) / ly.time
    assert ly.verdict == "not chaotic"
    assert abs(ly.exponent) <= bound
