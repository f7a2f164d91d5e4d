"""Tests of the distinct-monomial cubic force against full tensor contractions."""
from itertools import permutations
from math import comb

import numpy as np
import pytest

from panelflutter_cli.rom.forces import CubicForce


def random_tensors(n, seed=0, scale2=1e6, scale3=1e9):
    """Random Kq (not symmetric) and Kqq symmetrised in its last three indices."""
    rng = np.random.default_rng(seed)
    Kq = scale2 * rng.standard_normal((n, n, n))
    R = scale3 * rng.standard_normal((n, n, n, n))
    Kqq = sum(R.transpose((0,) + tuple(1 + p for p in perm)) for perm in permutations(range(3))) / 6
    return Kq, Kqq


def full_force(Kq, Kqq, q):
    return np.einsum("rst,s,t->r", Kq, q, q) + np.einsum("rstu,s,t,u->r", Kqq, q, q, q)


def full_jac(Kq, Kqq, q):
    J2 = np.einsum("rst,t->rs", Kq, q) + np.einsum("rts,t->rs", Kq, q)
    J3 = np.einsum("rstu,t,u->rs", Kqq, q, q) + np.einsum("rtsu,t,u->rs", Kqq, q, q) \
        + np.einsum("rtus,t,u->rs", Kqq, q, q)
    return J2 + J3


@pytest.mark.parametrize("n", [1, 3, 16])
def test_monomial_counts(n):
    cf = CubicForce.from_tensors(*random_tensors(n))
    assert cf.C2.shape == (n, n * (n + 1) // 2)
    assert cf.C3.shape == (n, comb(n + 2, 3))


@pytest.mark.parametrize("n", [1, 3, 16])
def test_force_matches_einsum(n):
    Kq, Kqq = random_tensors(n, seed=n)
    cf = CubicForce.from_tensors(Kq, Kqq)
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        q = 1e-3 * rng.standard_normal(n)
        ref = full_force(Kq, Kqq, q)
        # scale: sum of absolute terms, so cancellation does not make the test unfair
        scale = np.einsum("rst,s,t->r", abs(Kq), abs(q), abs(q)) \
            + np.einsum("rstu,s,t,u->r", abs(Kqq), abs(q), abs(q), abs(q))
        assert np.all(np.abs(cf.force(q) - ref) <= 1e-12 * scale.max())


def test_force_exact_for_nonsymmetric_kqq():
    rng = np.random.default_rng(7)
    n = 4
    Kq = rng.standard_normal((n, n, n))
    Kqq = rng.standard_normal((n, n, n, n))  # deliberately not symmetric
    cf = CubicForce.from_tensors(Kq, Kqq)
    q = rng.standard_normal(n)
    np.testing.assert_allclose(cf.force(q), full_force(Kq, Kqq, q), rtol=1e-12, atol=1e-12 * 64)


@pytest.mark.parametrize("n", [1, 3, 16])
def test_jacobian_matches_einsum_and_fd(n):
    Kq, Kqq = random_tensors(n, seed=2 * n)
    cf = CubicForce.from_tensors(Kq, Kqq)
    rng = np.random.default_rng(3 * n)
    q = 1e-3 * rng.standard_normal(n)
    J = cf.jacobian(q)
    Jref = full_jac(Kq, Kqq, q)
    assert np.abs(J - Jref).max() <= 1e-12 * np.abs(Jref).max()
    # central differences: error O(eps^2 * f''') relative, eps = 1e-4 |q|
    eps = 1e-4 * np.linalg.norm(q)
    Jfd = np.empty((n, n))
    for s in range(n):
        e = np.zeros(n)
        e[s] = eps
        Jfd[:, s] = (cf.force(q + e) - cf.force(q - e)) / (2 * eps)
    assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(J).max()


@pytest.mark.parametrize("n", [1, 3, 16])
def test_secant_matches_paper_form(n):
    Kq, Kqq = random_tensors(n, seed=5 * n)
    cf = CubicForce.from_tensors(Kq, Kqq)
    q = 1e-3 * np.random.default_rng(n).standard_normal(n)
    S = cf.secant(q)
    Sref = np.einsum("rst,t->rs", Kq, q) + np.einsum("rstu,t,u->rs", Kqq, q, q)
    assert np.abs(S - Sref).max() <= 1e-12 * np.abs(Sref).max()
    f = full_force(Kq, Kqq, q)
    assert np.abs(S @ q - f).max() <= 1e-12 * np.abs(S).max() * np.abs(q).max() * n


def test_scaled_is_matrix_times_force():
    n = 5
    Kq, Kqq = random_tensors(n, seed=11)
    cf = CubicForce.from_tensors(Kq, Kqq)
    A = np.random.default_rng(1).standard_normal((n, n))
    q = 1e-3 * np.random.default_rng(2).standard_normal(n)
    cs = cf.scaled(A)
    np.testing.assert_allclose(cs.force(q), A @ cf.force(q), rtol=1e-11, atol=1e-12 * np.abs(A @ cf.force(q)).max())
    np.testing.assert_allclose(cs.secant(q), A @ cf.secant(q), rtol=1e-10, atol=1e-12 * np.abs(A @ cf.secant(q)).max())


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="Kqq"):
        CubicForce.from_tensors(np.zeros((2, 2, 2)), np.zeros((2, 2, 2)))
