"""Tangent propagation of small reference systems (Lorenz, van der Pol) for the Lyapunov tests:
classical RK4 written in numpy, independent of the compiled modal integrators."""
from __future__ import annotations

from typing import Callable


def rk4_tangent(f: Callable, jac: Callable, dt: float, steps: int) -> Callable:
    """An ``advance(x, v)`` for :func:`benettin`: ``steps`` RK4 steps of ``dt`` on ``x' = f(x)`` and
    ``v' = jac(x) v`` (small systems written in numpy)."""
    def advance(x, v):
        for _ in range(steps):
            k1, l1 = f(x), jac(x) @ v
            x2, v2 = x + 0.5 * dt * k1, v + 0.5 * dt * l1
            k2, l2 = f(x2), jac(x2) @ v2
            x3, v3 = x + 0.5 * dt * k2, v + 0.5 * dt * l2
            k3, l3 = f(x3), jac(x3) @ v3
            x4, v4 = x + dt * k3, v + dt * l3
            k4, l4 = f(x4), jac(x4) @ v4
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            v = v + dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
        return x, v
    return advance
