"""Perturbations that another machine would cause, as context managers around a computation in this process.

Each one changes the floating-point path of the computation and none changes its physics:

``blas1``, ``blas2``, ``blas3``
    The BLAS libraries limited to 1, 2 and 3 threads (threadpoolctl): other reduction splits in
    GEMM/GEMV and in LAPACK's blocked kernels. OpenBLAS defaults to one thread per core, so on a
    2-core machine ``blas2`` is the unperturbed path and ``blas3`` stands for a machine with more
    cores. ``OPENBLAS_CORETYPE`` and ``OPENBLAS_L2_SIZE`` are left as the machine sets them.
``matrix``
    Every FE matrix (``assemble_model``) and every modal matrix (``build_from_parts``) multiplied
    entry by entry by ``1 + 1e-13 r`` with ``r`` seeded uniform in [-1, 1]; symmetric matrices
    stay symmetric (``r`` symmetrised, and over the last indices of the modal tensors), and the
    model's identity ``Cq = Bv.T`` is kept.
``permute``
    The node numbering permuted at random (seeded), the triangles reordered and each triangle's
    vertices rotated (still counter-clockwise): the same geometric mesh, every assembled sum and
    every factorisation done in another order. Cell ids stay geometric, so patches cover the same
    cells.
``mirror``
    The numbering of the mirror image: nodes numbered from x = a towards x = 0 (node ``i`` of a
    row becomes node ``nx - i``), cells likewise, the two triangles of a cell swapped. Same
    geometry, same physics, sums in the mirrored order.

:class:`PanelMesh` documents the node numbering ``i + (nx + 1) j``, and some consumers rely on it
(``PanelMesh.edge_nodes``, the sine projections of ``fe.modes`` that label the modes,
``control_stage.displacement_matrix``): a renumbered mesh finds its edges from its nodes' grid
indices, the grid readers of :data:`GRID_READERS` get the field in grid order, and the modal model
is returned with its per-node arrays (``nodes``, ``w_modes``) back in grid order. Assembly,
condensation, the eigensolver and every projection still run in the renumbered order.

``python -m tests.regression.perturb`` prints, for one small modal model, how far each
perturbation moves the modal matrices (the floating-point path changed) and the frequencies
(the physics did not).
"""
from __future__ import annotations

import contextlib
import dataclasses
import sys
from typing import Callable, Iterator

import numpy as np
import scipy.sparse as sp

EPS = 1e-13
SEED = 20261216


#: The builds of a design-level round-off measurement (Riccati residuals, gain spreads): (BLAS threads,
#: relative noise of :func:`noisy_modal`, seed)
DESIGN_BUILDS = ((1, 0.0, 0), (2, 0.0, 0), (1, EPS, 1), (1, EPS, 2))


def noisy_modal(model, rel: float, seed: int):
    """``model`` (a ``ModalModel``) with M, K, Cs, G, Ax, Ay, Bv, Cq multiplied entry by entry by ``1 + rel r``,
    ``r`` uniform in [-1, 1] from ``numpy.random.default_rng(seed)``, drawn in that order; ``model`` itself
    when ``rel`` is 0. Unlike ``matrix`` not symmetrised: noise on a design's inputs, not on the FE path."""
    if not rel:
        return model
    rng = np.random.default_rng(seed)
    f = lambda X: X * (1 + rel * rng.uniform(-1, 1, X.shape))  # noqa: E731
    return dataclasses.replace(model, M=f(model.M), K=f(model.K), Cs=f(model.Cs), G=f(model.G),
                               Ax=f(model.Ax), Ay=f(model.Ay), Bv=f(model.Bv), Cq=f(model.Cq))


@contextlib.contextmanager
def _replaced(module_name: str, attr: str, make_wrapper: Callable, home: bool = True) -> Iterator[None]:
    """Replace ``module.attr`` by ``make_wrapper(original)`` in every loaded module that imported it by name
    (and in ``module`` itself when ``home``)."""
    import importlib

    mod = importlib.import_module(module_name)
    orig = getattr(mod, attr)
    wrapper = make_wrapper(orig)
    patched = []
    for m in list(sys.modules.values()):
        name = getattr(m, "__name__", "") or ""
        if not (name.startswith("panelflutter_cli") or name.startswith("studies")):
            continue
        if getattr(m, attr, None) is orig and (home or m is not mod):
            setattr(m, attr, wrapper)
            patched.append(m)
    try:
        yield
    finally:
        for m in patched:
            setattr(m, attr, orig)


def _import_all() -> None:
    """Import the modules whose names the wrappers replace, so that every binding exists before patching."""
    import panelflutter_cli.fe.assembly  # noqa: F401
    import panelflutter_cli.fe.mesh  # noqa: F401
    import panelflutter_cli.rom.build  # noqa: F401
    import panelflutter_cli.rom.static  # noqa: F401


# ---------------------------------------------------------------- BLAS threads
@contextlib.contextmanager
def blas_threads(n: int) -> Iterator[None]:
    """Every BLAS library limited to ``n`` threads."""
    import scipy.linalg  # noqa: F401  (loads SciPy's own OpenBLAS, so that it is limited too)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=n, user_api="blas"):
        yield


# ---------------------------------------------------------------- 1e-13 matrix noise
def _sym(r: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """Average of ``r`` over every permutation of ``axes`` (a symmetric perturbation pattern)."""
    import itertools

    perms = list(itertools.permutations(axes))
    out = np.zeros_like(r)
    for p in perms:
        order = list(range(r.ndim))
        for src, dst in zip(axes, p):
            order[src] = dst
        out += np.transpose(r, order)
    return out / len(perms)


def _noisy_dense(A: np.ndarray, rng, sym_axes: tuple[int, ...] = ()) -> np.ndarray:
    r = rng.uniform(-1.0, 1.0, A.shape)
    if sym_axes:
        r = _sym(r, sym_axes)
    return A * (1.0 + EPS * r)


def _noisy_sparse(A, rng, symmetric: bool):
    A = sp.csr_matrix(A, copy=True)
    R = A.copy()
    R.data = rng.uniform(-1.0, 1.0, R.nnz)
    if symmetric:
        R = 0.5 * (R + R.T)
    return (A + EPS * A.multiply(R)).tocsr()


@contextlib.contextmanager
def matrix_noise(seed: int = SEED) -> Iterator[None]:
    """FE and modal matrices multiplied entry-wise by ``1 + 1e-13 r``, r seeded uniform in [-1, 1]."""
    _import_all()
    rng = np.random.default_rng(seed)

    def wrap_assemble(orig):
        def assemble_model(*args, **kwargs):
            fe = orig(*args, **kwargs)
            sym = {"Kb": True, "Km": True, "Mb": True, "G": True, "Kbm": False, "Ax": False, "Ay": False}
            new = {k: _noisy_sparse(getattr(fe, k), rng, s) for k, s in sym.items()}
            new["Fb"] = _noisy_dense(fe.Fb, rng)
            new["Fm"] = _noisy_dense(fe.Fm, rng)
            return dataclasses.replace(fe, **new)
        return assemble_model

    def wrap_build(orig):
        def build_from_parts(*args, **kwargs):
            model, info = orig(*args, **kwargs)
            new = {k: _noisy_dense(getattr(model, k), rng, (0, 1)) for k in ("M", "K", "G")}
            new.update({k: _noisy_dense(getattr(model, k), rng) for k in ("Ax", "Ay", "omega")})
            new["Cs"] = np.diag(_noisy_dense(np.diag(model.Cs), rng))
            new["Kq"] = _noisy_dense(model.Kq, rng, (1, 2))
            new["Kqq"] = _noisy_dense(model.Kqq, rng, (1, 2, 3))
            new["Bv"] = _noisy_dense(model.Bv, rng)
            same = np.array_equal(model.Cq, model.Bv.T)
            new["Cq"] = new["Bv"].T.copy() if same else _noisy_dense(model.Cq, rng)
            return dataclasses.replace(model, **new), info
        return build_from_parts

    with _replaced("panelflutter_cli.fe.assembly", "assemble_model", wrap_assemble), \
            _replaced("panelflutter_cli.rom.build", "build_from_parts", wrap_build):
        yield


# ---------------------------------------------------------------- renumbered meshes
def _renumbered_mesh_class():
    from panelflutter_cli.fe.mesh import PanelMesh

    @dataclasses.dataclass(frozen=True)
    class RenumberedMesh(PanelMesh):
        """A :class:`PanelMesh` whose nodes and triangles are numbered in another order.

        ``canonical`` maps each node to its index ``i + (nx + 1) j`` in :func:`rect_mesh`'s
        numbering; the edges are found from it instead of from the node number.
        """

        canonical: np.ndarray = None

        def edge_nodes(self, edge: str) -> np.ndarray:
            i = self.canonical % (self.nx + 1)
            j = self.canonical // (self.nx + 1)
            sel = {"x0": i == 0, "xa": i == self.nx, "y0": j == 0, "yb": j == self.ny}[edge]
            return np.flatnonzero(sel)

    return RenumberedMesh


def renumber(mesh, old_of_new: np.ndarray, elem_order: np.ndarray, rotate: np.ndarray):
    """The same mesh with node ``k`` = old node ``old_of_new[k]``, triangles in ``elem_order``,
    each triangle's vertices rolled by ``rotate[e]`` (0, 1 or 2: orientation kept)."""
    cls = _renumbered_mesh_class()
    new_of_old = np.empty_like(old_of_new)
    new_of_old[old_of_new] = np.arange(old_of_new.size)
    tris = new_of_old[mesh.tris[elem_order]]
    rows = np.arange(tris.shape[0])[:, None]
    cols = (np.arange(3)[None, :] + np.asarray(rotate)[:, None]) % 3
    tris = np.ascontiguousarray(tris[rows, cols])
    return cls(a=mesh.a, b=mesh.b, nx=mesh.nx, ny=mesh.ny, nodes=mesh.nodes[old_of_new].copy(), tris=tris,
               cell=mesh.cell[elem_order].copy(), canonical=old_of_new.copy())


def _random_numbering(mesh, rng):
    return rng.permutation(mesh.n_nodes), rng.permutation(mesh.n_elem), rng.integers(0, 3, mesh.n_elem)


def _mirror_numbering(mesh, rng=None):
    nx, ny = mesh.nx, mesh.ny
    k = np.arange(mesh.n_nodes)
    i, j = k % (nx + 1), k // (nx + 1)
    old_of_new = (nx - i) + (nx + 1) * j
    c = np.arange(mesh.n_cells)
    ci, cj = c % nx, c // nx
    old_cell = (nx - 1 - ci) + nx * cj                      # cell of the mirrored numbering
    elem_order = np.column_stack([2 * old_cell + 1, 2 * old_cell]).ravel()
    return old_of_new, elem_order, np.zeros(mesh.n_elem, dtype=np.int64)


def _canonical_index(nodes: np.ndarray, a: float, b: float, nx: int, ny: int) -> np.ndarray:
    i = np.rint(nodes[:, 0] / a * nx).astype(np.int64)
    j = np.rint(nodes[:, 1] / b * ny).astype(np.int64)
    return i + (nx + 1) * j


#: functions of ``panelflutter_cli.fe.modes`` that reshape a nodal field (n_nodes, k) onto the node
#: grid ``i + (nx + 1) j`` documented by :class:`PanelMesh`; under a renumbered mesh they are given
#: the field in that order (the renumbering perturbs the FE path, not this documented contract)
GRID_READERS = ("_signed_projections",)


@contextlib.contextmanager
def renumbered(numbering: Callable, seed: int = SEED) -> Iterator[None]:
    """Every mesh from ``rect_mesh`` renumbered by ``numbering(mesh, rng)``; modal models back in canonical node order."""
    _import_all()
    rng = np.random.default_rng(seed)

    def wrap_mesh(orig):
        def rect_mesh(a, b, nx, ny, *args, **kwargs):
            m = orig(a, b, nx, ny, *args, **kwargs)
            return renumber(m, *numbering(m, rng))
        return rect_mesh

    def wrap_build(orig):
        def build_from_parts(plies, a, b, nx, ny, *args, **kwargs):
            model, info = orig(plies, a, b, nx, ny, *args, **kwargs)
            order = np.argsort(_canonical_index(model.nodes, a, b, nx, ny))
            new = {"nodes": model.nodes[order].copy(), "w_modes": model.w_modes[order].copy()}
            for f in ("triangles", "tris"):             # connectivity, if the model carries it
                if hasattr(model, f):
                    inv = np.empty_like(order)
                    inv[order] = np.arange(order.size)
                    new[f] = inv[np.asarray(getattr(model, f))]
            return dataclasses.replace(model, **new), info
        return build_from_parts

    def wrap_grid(orig):
        # functions that read nodal fields on the documented node grid i + (nx + 1) j get that view
        def on_grid(mesh, W, *args, **kwargs):
            canonical = getattr(mesh, "canonical", None)
            if canonical is not None:
                Wg = np.empty_like(W)
                Wg[canonical] = W
                W = Wg
            return orig(mesh, W, *args, **kwargs)
        return on_grid

    import panelflutter_cli.fe.modes as fmodes

    with contextlib.ExitStack() as stack:
        # not in fe.mesh itself: artifacts.modal_triangles regenerates the canonical mesh from it
        stack.enter_context(_replaced("panelflutter_cli.fe.mesh", "rect_mesh", wrap_mesh, home=False))
        stack.enter_context(_replaced("panelflutter_cli.rom.build", "build_from_parts", wrap_build))
        for name in GRID_READERS:
            if hasattr(fmodes, name):
                stack.enter_context(_replaced("panelflutter_cli.fe.modes", name, wrap_grid))
        yield


#: name -> context-manager factory; the harness applies each one in turn
PERTURBATIONS: dict[str, Callable[[], contextlib.AbstractContextManager]] = {
    "blas1": lambda: blas_threads(1),
    "blas2": lambda: blas_threads(2),
    "blas3": lambda: blas_threads(3),
    "matrix": lambda: matrix_noise(),
    "permute": lambda: renumbered(_random_numbering),
    "mirror": lambda: renumbered(_mirror_numbering),
}


# ---------------------------------------------------------------- evidence
def demo_model(perturbation: str | None, nx: int = 6, count: int = 9):
    """Modal model of the SS square with a piezo patch per cell (``configs/isotropic_square_piezo.yaml``, nx x nx, 9 modes)."""
    from pathlib import Path

    from panelflutter_cli.case import load_case

    root = Path(__file__).resolve().parents[2]
    case = load_case(root / "configs" / "isotropic_square_piezo.yaml",
                     [f"mesh.nx={nx}", f"mesh.ny={nx}", f"modes.count={count}", "modes.mn_max=[3,3]"])
    ctx = PERTURBATIONS[perturbation]() if perturbation else contextlib.nullcontext()
    with ctx:
        import panelflutter_cli.rom.build as mb
        model, _ = mb.build_modal_model(case)
    return model


def _aligned(ref, model) -> dict[str, np.ndarray]:
    """Modal matrices of ``model`` with each mode's sign chosen like ``ref``'s (mode shapes are defined up to sign)."""
    s = np.sign(np.sum(ref.w_modes * model.w_modes, axis=0))
    s[s == 0] = 1.0
    S = np.diag(s)
    return {"M": S @ model.M @ S, "K": S @ model.K @ S, "Ax": S @ model.Ax @ S, "Ay": S @ model.Ay @ S,
            "G": S @ model.G @ S, "Bv": S @ model.Bv,
            "Kqq": np.einsum("rstu,r,s,t,u->rstu", model.Kqq, s, s, s, s)}


def fp_effect(perturbation: str, ref=None) -> dict:
    """How far ``perturbation`` moves the modal matrices (max |diff| / max |ref| over M, K, Ax, Ay, G, Bv, Kqq)
    and the frequencies (max relative), against the unperturbed model; also whether the labels agree."""
    ref = ref if ref is not None else demo_model(None)
    got = demo_model(perturbation)
    a, b = _aligned(ref, ref), _aligned(ref, got)
    mat = max(float(np.abs(b[k] - a[k]).max() / np.abs(a[k]).max()) for k in a if a[k].size)
    freq = float(np.max(np.abs(got.omega - ref.omega) / ref.omega))
    return {"perturbation": perturbation, "matrix_rel_diff": mat, "frequency_rel_diff": freq,
            "labels_equal": bool(np.array_equal(got.mn, ref.mn))}


def main() -> int:
    ref = demo_model(None)
    print(f"{'perturbation':<12} {'modal matrices':>15} {'frequencies':>12} labels")
    for name in PERTURBATIONS:
        r = fp_effect(name, ref)
        print(f"{name:<12} {r['matrix_rel_diff']:15.2e} {r['frequency_rel_diff']:12.2e} "
              f"{'equal' if r['labels_equal'] else 'DIFFER'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
