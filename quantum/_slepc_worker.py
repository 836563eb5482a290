"""SLEPc worker: the k eigenpairs of Hψ = E Mψ nearest σ, run by an interpreter with petsc4py.

This file is executed as a *script* (never imported by the package) by an interpreter that has
petsc4py/slepc4py with complex scalars — Debian's ``/usr/bin/python3`` with the
``python3-{petsc4py,slepc4py}-complex`` packages, which has numpy 1.24 and no scipy — so it
imports only the standard library, numpy and petsc4py/slepc4py. It runs under ``mpiexec``
unchanged: every rank reads its block of rows of the CSR arrays (memory-mapped ``.npy``
files), and rank 0 gathers and writes the result.

    [mpiexec -n P] python3 _slepc_worker.py DIR K SIGMA [TOL]

DIR holds ``{H,M}_{indptr,indices,data}.npy``; the result is ``DIR/eigenvalues.npy``,
``DIR/eigenvectors.npy`` (n × nconv, columns) and ``DIR/info.json``. Exit status 3 means
petsc4py/slepc4py could not be imported (the message says why), 4 that SLEPc did not converge.

Recipe (measured, /work/shared/NOTES.md): generalised Hermitian problem (GHEP), shift-invert
about σ with ``ksp preonly`` + ``pc lu`` factored by MUMPS. PETSc's own ``pc cholesky`` gave
wrong eigenvalues (error 0.027) for a complex Hermitian matrix, and MUMPS' Cholesky is for
complex *symmetric* matrices, so LU it is.
"""

import json
import sys
import time

import numpy as np


def _local_csr(directory, name, rstart, rend):
    """Rows [rstart, rend) of the CSR matrix ``name`` stored in ``directory``."""
    indptr = np.load(f"{directory}/{name}_indptr.npy", mmap_mode="r")
    indices = np.load(f"{directory}/{name}_indices.npy", mmap_mode="r")
    data = np.load(f"{directory}/{name}_data.npy", mmap_mode="r")
    a, b = int(indptr[rstart]), int(indptr[rend])
    return (np.asarray(indptr[rstart:rend + 1] - a),
            np.asarray(indices[a:b]), np.asarray(data[a:b]))


def main(argv):
    directory, k, sigma = argv[0], int(argv[1]), float(argv[2])
    tol = float(argv[3]) if len(argv) > 3 else 1e-12
    try:
        import petsc4py

        petsc4py.init(sys.argv[:1])
        from petsc4py import PETSc
        from slepc4py import SLEPc
    except Exception as exc:  # ImportError, or a PETSc library that fails to load
        print(f"cannot import petsc4py/slepc4py: {exc}", file=sys.stderr)
        return 3
    if np.dtype(PETSc.ScalarType).kind != "c":
        print(f"petsc4py has real scalars ({np.dtype(PETSc.ScalarType)}): point PETSC_DIR and "
              "SLEPC_DIR at the complex flavour", file=sys.stderr)
        return 3
    t0 = time.perf_counter()
    comm = PETSc.COMM_WORLD
    rank, size = comm.getRank(), comm.getSize()
    indptr = np.load(f"{directory}/H_indptr.npy", mmap_mode="r")
    n = len(indptr) - 1
    # PETSc's default row split (n // size, the first n % size ranks one more)
    counts = [n // size + (r < n % size) for r in range(size)]
    rstart = sum(counts[:rank])
    rend = rstart + counts[rank]
    itype, stype = PETSc.IntType, PETSc.ScalarType
    mats = []
    for name in ("H", "M"):
        ip, ix, d = _local_csr(directory, name, rstart, rend)
        A = PETSc.Mat().createAIJ(size=((counts[rank], n), (counts[rank], n)),
                                  csr=(ip.astype(itype), ix.astype(itype), d.astype(stype)),
                                  comm=comm)
        A.assemble()
        mats.append(A)
    H, M = mats
    t1 = time.perf_counter()

    def solver(nev, deflate=None, st=None):
        eps = SLEPc.EPS().create(comm)
        eps.setOperators(H, M)
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
        eps.setDimensions(nev=nev)
        eps.setTarget(sigma)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
        eps.setTolerances(tol=tol, max_it=1000)
        if st is None:
            st = eps.getST()
            st.setType(SLEPc.ST.Type.SINVERT)
            ksp = st.getKSP()
            ksp.setType(PETSc.KSP.Type.PREONLY)
            pc = ksp.getPC()
            pc.setType(PETSc.PC.Type.LU)
            pc.setFactorSolverType("mumps")
        else:
            eps.setST(st)        # the same factorisation of H - σM
        if deflate:
            eps.setDeflationSpace(deflate)
        eps.setFromOptions()     # -eps_* / -st_* options from PETSC_OPTIONS still apply
        eps.solve()
        pairs = []
        for i in range(eps.getConverged()):
            v = H.createVecRight()
            pairs.append((eps.getEigenpair(i, v).real, v))
        return eps, pairs

    eps, pairs = solver(k)
    iterations = eps.getIterationNumber()
    if len(pairs) < k:
        if rank == 0:
            print(f"SLEPc converged {len(pairs)} of {k} eigenpairs in {iterations} "
                  "iterations", file=sys.stderr)
        return 4
    # Completeness check. A Krylov method sees an exactly degenerate eigenspace (the
    # icosphere's symmetry keeps 3-, 4- and 5-fold degeneracies) only through rounding, and
    # can return a cluster with a member missing (seen: 4 of 5 at 642 vertices, k = 20).
    # So solve again in the M-orthogonal complement of what converged (same factorisation):
    # any eigenvalue there below the k-th found one was missed; add it and repeat.
    checks = 0
    while checks < 10:
        checks += 1
        pairs.sort(key=lambda p: p[0])
        top = pairs[k - 1][0]
        _, extra = solver(4, deflate=[v for _, v in pairs], st=eps.getST())
        missed = [p for p in extra if p[0] < top * (1 + 1e-10)]
        if not missed:
            break
        pairs.extend(missed)
    pairs.sort(key=lambda p: p[0])
    nconv = len(pairs)
    t2 = time.perf_counter()

    values = np.array([w for w, _ in pairs])
    vectors = np.empty((n, nconv), dtype=complex) if rank == 0 else None
    scatter, full = PETSc.Scatter.toZero(pairs[0][1])
    for i, (_, v) in enumerate(pairs):
        scatter.scatter(v, full, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        if rank == 0:
            vectors[:, i] = full.getArray()
    if rank == 0:
        np.save(f"{directory}/eigenvalues.npy", values)
        np.save(f"{directory}/eigenvectors.npy", vectors)
        info = {"nconv": nconv, "iterations": iterations, "checks": checks, "ranks": size,
                "load_s": t1 - t0, "solve_s": t2 - t1, "petsc": list(PETSc.Sys.getVersion())}
        with open(f"{directory}/info.json", "w") as fh:
            json.dump(info, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
