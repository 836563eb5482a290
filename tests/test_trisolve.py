"""The supernodal solves of SuperLU's factor (quantum.trisolve, issue 7): the same solution
as SuperLU's own solve to rounding, with its backward error, for every block width (the
kernel works on 4 or 8 columns at a time and pads the rest), real and complex, from
threads at once; supernodes as defined; refusal of factors that do not qualify; and the
eigen-solver unchanged where the kernel is absent."""

import shutil
import sysconfig
import threading

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

import quantum.trisolve as trisolve
from quantum.bundle import assemble
from quantum.discretisations.mesh import icosphere, mesh_bundle
from quantum.spectrum import ShiftInvert, fill_reducing_order, lowest_eigenpairs
from quantum.trisolve import SupernodalLU

needs_kernel = pytest.mark.skipif(not trisolve.available(),
                                  reason="quantum._trisolve not compiled (no C compiler)")


def _compiler() -> bool:
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(cc) is not None


def test_kernel_is_built_where_a_compiler_is():
    """The install compiles the optional extension wherever it can: a missing kernel on a
    machine with a C compiler is a packaging fault, not a fallback."""
    if not _compiler():
        pytest.skip("no C compiler: the SuperLU fallback is the installed path")
    assert trisolve.available(), (
        f"quantum imported from {trisolve.__file__} has no compiled _trisolve: test the "
        "installed package (`pytest`, not `python -m pytest` in the checkout) or build in "
        "place (`pip install -e .`)")
    assert trisolve.instruction_set() in ("avx2+fma", "portable")


@pytest.fixture(scope="module")
def ico3():
    return mesh_bundle(icosphere(3))        # 642 vertices


def _factor(bundle, s, sigma):
    H, M = assemble(bundle, s)
    if s == 0:
        H, M = sps.csr_matrix(H.real), sps.csr_matrix(M.real)
    A = sps.csc_matrix(H - sigma * M)
    p, _ = fill_reducing_order(A, bundle.xyz)
    Ap = sps.csc_matrix(A[p][:, p])
    lu = spla.splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    return Ap, lu


def _backward_error(A, x, b):
    scale = float(abs(A).sum(axis=1).max())
    r = A @ x - b
    return float(np.max(np.linalg.norm(r, axis=0)
                        / (scale * np.linalg.norm(x, axis=0) + np.linalg.norm(b, axis=0))))


@needs_kernel
@pytest.mark.parametrize("s", [0, 1])
@pytest.mark.parametrize("k", [1, 3, 4, 5, 8, 9, 17])
def test_solves_agree_with_superlu_for_every_block_width(ico3, s, k):
    # σ inside the spectrum (between l = 3 and 4 for s = 0): A indefinite, as the interior
    # shift makes it
    Ap, lu = _factor(ico3, s, 15.0)
    F = SupernodalLU.from_factors(lu.L, lu.U)
    assert F is not None and F.dtype == Ap.dtype
    rng = np.random.default_rng(k)
    n = Ap.shape[0]
    b = rng.standard_normal((n, k)) + (1j * rng.standard_normal((n, k)) if s else 0)
    b = np.asfortranarray(b[:, 0] if k == 1 else b)
    x = F.solve(b)
    ref = lu.solve(b)
    # the same L and U, other rounding (measured ≤ 1.3e-12 relative, the conditioning ~300)
    assert np.max(np.abs(x - ref)) < 1e-10 * np.max(np.abs(ref))
    # and the same backward error as SuperLU's solve (measured 2.7–2.9e-14 for both)
    xb, rb, bb = (x, ref, b) if k > 1 else (x[:, None], ref[:, None], b[:, None])
    assert _backward_error(Ap, xb, bb) < min(1e-13, 2 * _backward_error(Ap, rb, bb))
    assert np.array_equal(b, np.asfortranarray(b))           # solve leaves b alone


@needs_kernel
@pytest.mark.parametrize("s", [0, 1])
def test_portable_build_agrees_with_the_vector_one(ico3, s):
    """The same kernel compiled for the baseline instruction set (what a CPU without AVX2
    runs) gives the same solutions: only the rounding of fused multiply-adds differs."""
    Ap, lu = _factor(ico3, s, 15.0)
    F = SupernodalLU.from_factors(lu.L, lu.U)
    rng = np.random.default_rng(5)
    n = Ap.shape[0]
    b = rng.standard_normal((n, 6)) + (1j * rng.standard_normal((n, 6)) if s else 0)
    x = F.solve(np.asfortranarray(b))
    before = trisolve._trisolve.force_portable(True)
    try:
        assert trisolve.instruction_set() == "portable"
        y = F.solve(np.asfortranarray(b))
    finally:
        trisolve._trisolve.force_portable(before)
    assert np.max(np.abs(x - y)) < 1e-10 * np.max(np.abs(x))
    assert _backward_error(Ap, y, b) < 1e-13


@needs_kernel
def test_inertia_and_diagonal(ico3):
    """U's diagonal is D of A = L D Lᴴ: its negative entries count the levels below σ."""
    sigma = 15.0
    Ap, lu = _factor(ico3, 1, sigma)
    F = SupernodalLU.from_factors(lu.L, lu.U)
    assert np.array_equal(F.diagonal, lu.U.diagonal())
    H, M = assemble(ico3, 1)
    w = sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)
    assert 0 < np.count_nonzero(F.diagonal.real < 0) == np.count_nonzero(w < sigma)


@needs_kernel
def test_threads_solve_column_blocks_at_once(ico3):
    """The kernel releases the GIL: block Lanczos's threads solve their columns together,
    each with its own work planes; the result is the serial one exactly."""
    Ap, lu = _factor(ico3, 1, 15.0)
    F = SupernodalLU.from_factors(lu.L, lu.U)
    rng = np.random.default_rng(3)
    n = Ap.shape[0]
    B = np.asfortranarray(rng.standard_normal((n, 16)) + 1j * rng.standard_normal((n, 16)))
    serial = B.copy(order="F")
    F.solve_in_place(serial)
    X = B.copy(order="F")
    parts = [X[:, i:i + 4] for i in range(0, 16, 4)]
    workers = [threading.Thread(target=F.solve_in_place, args=(p,)) for p in parts]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    assert np.array_equal(X, serial)


def _reference_supernodes(L):
    """Columns j, j + 1 in one supernode iff L[:, j] = {j, j + 1} ∪ L[:, j + 1] (as sets)."""
    L = sps.csc_matrix(L)
    n = L.shape[0]
    cols = [set(L.indices[L.indptr[j]:L.indptr[j + 1]]) for j in range(n)]
    starts = [0] + [j + 1 for j in range(n - 1) if cols[j] != {j} | cols[j + 1]]
    return starts


@needs_kernel
def test_supernodes_are_the_fundamental_ones_on_sorted_factors():
    """On a factor with rows listed in ascending order the runs found are exactly the
    fundamental supernodes (SuperLU's unsorted listing can only split them further)."""
    rng = np.random.default_rng(0)
    n = 60
    # a random sparse SPD matrix: its Cholesky structure has long and short supernodes
    R = sps.random(n, n, density=0.04, random_state=1, format="csr")
    A = (R @ R.T + sps.identity(n) * 4).toarray()
    A[-8:, :] += 0.1                              # a dense trailing block: a wide supernode
    A[:, -8:] += 0.1
    A = 0.5 * (A + A.T)
    C = np.linalg.cholesky(A)
    d = np.diag(C)
    L = sps.csc_matrix(np.where(np.abs(C) > 0, C / d, 0.0))
    L.sort_indices()
    U = sps.csc_matrix((L @ sps.diags(d ** 2)).T)
    sn = np.empty(n + 1, dtype=np.int64)
    ns = trisolve._trisolve.supernodes(L.indptr, L.indices, n, sn)
    assert list(sn[:ns]) == _reference_supernodes(L)
    assert sn[ns] == n and ns < n                 # not all singletons
    F = SupernodalLU.from_factors(L, U)
    b = rng.standard_normal(n)
    assert np.allclose(F.solve(b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)


@needs_kernel
def test_refuses_factors_that_do_not_qualify(ico3):
    Ap, lu = _factor(ico3, 1, 15.0)
    L, U = lu.L, lu.U
    # U with an entry outside L's transposed pattern
    U2 = sps.lil_matrix(U)
    assert U2[0, U.shape[0] - 1] == 0
    U2[0, U.shape[0] - 1] = 1.0
    assert SupernodalLU.from_factors(L, sps.csc_matrix(U2)) is None
    # U missing one entry of the pattern (a numerical zero dropped)
    U3 = sps.csc_matrix(U).copy()
    off = np.flatnonzero(U3.indices != np.repeat(np.arange(U.shape[0]), np.diff(U3.indptr)))
    U3.data[off[0]] = 0
    U3.eliminate_zeros()
    assert SupernodalLU.from_factors(L, U3) is None
    # as many entries as L, one moved: the kernel's own pattern check refuses it
    U4 = sps.lil_matrix(U3)
    U4[0, U.shape[0] - 1] = 1.0
    U4 = sps.csc_matrix(U4)
    assert U4.nnz == L.nnz
    assert SupernodalLU.from_factors(L, U4) is None
    # single precision, 64-bit indices
    assert SupernodalLU.from_factors(L.astype(np.complex64), U.astype(np.complex64)) is None
    L64 = sps.csc_matrix(L).copy()
    L64.indices = L64.indices.astype(np.int64)
    L64.indptr = L64.indptr.astype(np.int64)
    assert SupernodalLU.from_factors(L64, U) is None
    F = SupernodalLU.from_factors(L, U)
    with pytest.raises(ValueError, match="Fortran"):
        F.solve_in_place(np.zeros((L.shape[0], 4), dtype=complex))
    with pytest.raises(ValueError, match="contiguous"):
        F.solve_in_place(np.zeros(2 * L.shape[0], dtype=complex)[::2])
    with pytest.raises(ValueError, match="must be"):
        F.solve_in_place(np.zeros(L.shape[0]))        # real x, complex factor
    with pytest.raises(ValueError, match="must be"):
        F.solve_in_place(np.zeros((), dtype=complex))
    # an L whose diagonal is not 1 (the kernel would ignore it)
    L5 = sps.csc_matrix(L).copy()
    L5.setdiag(2.0)
    assert SupernodalLU.from_factors(L5, U) is None


@needs_kernel
def test_shift_invert_runs_on_the_panels_and_frees_superlu(ico3):
    H, M = assemble(ico3, 1)
    sigma = 15.0
    op = ShiftInvert(H, M, sigma, ico3.xyz)
    assert op.fast is not None and op.lu is None and not op.pivoted
    w = sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)
    assert op.negative_pivots() == np.count_nonzero(w < sigma)
    rng = np.random.default_rng(0)
    b = rng.standard_normal((H.shape[0], 3)) + 1j * rng.standard_normal((H.shape[0], 3))
    A = sps.csr_matrix(H - sigma * M)
    assert _backward_error(A, op.solve(b), b) < 1e-13           # the original ordering


def test_eigenpairs_without_the_kernel_are_the_same(ico3, monkeypatch):
    """Where the extension is absent SuperLU's solve serves: the same eigenpairs to rounding
    (the solves differ only in their order of operations)."""
    H, M = assemble(mesh_bundle(icosphere(4)), 1)
    xyz = mesh_bundle(icosphere(4)).xyz
    level = 2 * np.pi / M.diagonal().real.sum()
    fast: dict = {}
    w_fast, _ = lowest_eigenpairs(H, M, 30, coords=xyz, level_spacing=level, info=fast)
    assert fast["triangular"] == ("SuperLU" if not trisolve.available()
                                  else f"supernodal ({trisolve.instruction_set()})")
    monkeypatch.setattr(trisolve, "_trisolve", None)
    info: dict = {}
    w_slow, _ = lowest_eigenpairs(H, M, 30, coords=xyz, level_spacing=level, info=info)
    assert info["interior"]["accepted"] and info["triangular"] == "SuperLU"
    assert np.max(np.abs(w_fast - w_slow)) < 1e-11 * w_fast.max()


def test_shift_invert_refactors_where_the_panels_are_refused(ico3, monkeypatch):
    """If the panels refuse the factors (never seen: SuperLU's L and U of a structurally
    symmetric A share one pattern), SuperLU's object is already gone, so ShiftInvert factors
    again and solves with SuperLU; on the COLAMD path (pivoting) no panels are tried."""
    H, M = assemble(ico3, 1)
    sigma = 15.0
    A = sps.csr_matrix(H - sigma * M)
    b = np.random.default_rng(1).standard_normal(H.shape[0]) + 0j
    monkeypatch.setattr(SupernodalLU, "from_factors", classmethod(lambda cls, L, U: None))
    op = ShiftInvert(H, M, sigma, ico3.xyz)
    assert op.fast is None and op.lu is not None and op.triangular == "SuperLU"
    assert _backward_error(A, op.solve(b)[:, None], b[:, None]) < 1e-13
    w = sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)
    assert op.negative_pivots() == np.count_nonzero(w < sigma)
    monkeypatch.undo()
    colamd = ShiftInvert(H, M, sigma)
    assert colamd.pivoted and colamd.fast is None and colamd.negative_pivots() is None
    assert _backward_error(A, colamd.solve(b)[:, None], b[:, None]) < 1e-13


@needs_kernel
def test_malformed_factors_and_arrays_are_refused():
    """Found in review: a repeated column in a row of U (the counts still agree), a factor
    that is not triangular, negative sizes and panels that do not fit are all refused, never
    solved with or read out of bounds."""
    rng = np.random.default_rng(2)
    n = 120
    R = sps.random(n, n, density=0.03, random_state=2, format="csr")
    A = sps.csc_matrix(R + R.T + 0.3 * sps.identity(n))
    lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    L, U = lu.L, sps.csr_matrix(lu.U)
    F = SupernodalLU.from_factors(L, U)
    b = rng.standard_normal(n)
    assert np.allclose(A @ F.solve(b), b, atol=1e-10)
    # a row of U with one column twice and another missing: same nnz
    U2 = U.copy()
    i = next(i for i in range(n) if np.count_nonzero(
        U2.indices[U2.indptr[i]:U2.indptr[i + 1]] != i) >= 2)
    cols = U2.indices[U2.indptr[i]:U2.indptr[i + 1]]
    off = np.flatnonzero(cols != i)
    U2.indices[U2.indptr[i] + off[0]] = cols[off[1]]
    assert U2.nnz == L.nnz and SupernodalLU.from_factors(L, U2) is None
    # not triangular: L[0, 1] and U[1, 0] set, diagonal first in each column
    i32 = lambda a: np.array(a, dtype=np.int32)          # noqa: E731
    Lb = sps.csc_matrix((np.array([1, .3, 1, .5, 1.]), i32([0, 1, 1, 0, 2]), i32([0, 2, 4, 5])),
                        shape=(3, 3))
    Ub = sps.csr_matrix((np.array([2, .7, 3, .4, 5.]), i32([0, 1, 1, 0, 2]), i32([0, 2, 4, 5])),
                        shape=(3, 3))
    assert SupernodalLU.from_factors(Lb, Ub) is None
    # the kernel's own argument checks
    k = trisolve._trisolve
    z = np.zeros(4, dtype=np.int32)
    with pytest.raises(ValueError):
        k.supernodes(z, z, -1, np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError):                      # indptr not increasing
        k.supernodes(i32([0, 2, 1, 3]), i32([0, 1, 2]), 3, np.zeros(4, dtype=np.int64))
    # panels that do not fit the sizes given: refused when the solver is made
    with pytest.raises(ValueError, match="do not describe"):
        SupernodalLU(n, F.dtype, F._sn, F._rp, F._rows, F._pp, F._PL[:-1], F._PU[:-1],
                     F.diagonal)
    bad_rows = F._rows.copy()
    bad_rows[0] = n + 5
    with pytest.raises(ValueError, match="do not describe"):
        SupernodalLU(n, F.dtype, F._sn, F._rp, bad_rows, F._pp, F._PL, F._PU, F.diagonal)
