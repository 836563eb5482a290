/* Supernodal triangular solves of a SuperLU factor A = L U (no row pivoting, a symmetric
 * pattern): x <- U^-1 L^-1 x for a block of right-hand sides.
 *
 * Why: SuperLU's own solve (dgstrs/zgstrs) runs the off-diagonal part of U per right-hand
 * side as scalar column updates, and its small supernodes as scalar loops; on the
 * shift-invert operators of surface meshes (mean supernode width ~1.7) it ran at ~5 GFlop/s.
 * Here each supernode s (columns f..f+w-1 with one row structure below them, R_s) is a dense
 * row-major panel of w + |R_s| rows and w columns, for L and for U^T alike, and a block of
 * right-hand sides is held as row-major real and imaginary planes of 4 or 8 columns, so every
 * panel entry is one broadcast and a few 4-wide fused multiply-adds on rows that stay in
 * cache. On AVX2 + FMA (chosen at run time) a block of 8 vectors on the 40,962-vertex
 * icosphere (s = 1) takes 14 ms against SuperLU's 40, the copies in and out of the planes
 * included; elsewhere the same code runs on the portable vector width.
 *
 * Data (built by quantum/trisolve.py; indices int32, the layout scipy's SuperLU exports):
 *   sn[ns + 1]   first column of each supernode (sn[ns] = n)
 *   rp[ns + 1]   offsets of each supernode's rows below it in `rows`
 *   rows[...]    R_s (in SuperLU's order: the kernel needs none)
 *   pp[ns + 1]   offsets of each supernode's panel (in elements) in PL and PU
 *   PL, PU       panels: P[q * w + c] = L[t(q), f + c] and U[f + c, t(q)] for q >= c, where
 *                t(q) = f + q (q < w) or R_s[q - w]; the rest is not read
 *   dinv[n]      1 / U_jj
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef double v4 __attribute__((vector_size(32)));
typedef double v4u __attribute__((vector_size(32), aligned(8)));   /* unaligned access */

#define LD(p) (*(const v4u *)(p))
#define ST(p, v) (*(v4u *)(p) = (v))
#define BC(x) ((v4){(x), (x), (x), (x)})

typedef struct {
    int64_t ns;
    const int64_t *sn, *rp, *pp;
    const int32_t *rows;
    const double *PL, *PU, *dinv;      /* complex: interleaved (re, im) */
} Factor;

/* Forward solve with L (unit diagonal), then the backward solve with U, on planes of
 * NR = 4 * NV right-hand sides: xr[i * NR + k] (and xi for complex). NV and CPLX are
 * compile-time constants after inlining. Two accumulator sets in the forward dot products
 * halve the dependency chains of the fused multiply-adds. */
static inline __attribute__((always_inline)) void
lu_solve(const Factor *F, double *xr, double *xi, const int NV, const int CPLX)
{
    const int NR = 4 * NV;
    const int E = CPLX ? 2 : 1;                 /* doubles per panel entry */
    for (int64_t s = 0; s < F->ns; s++) {
        const int64_t f = F->sn[s], w = F->sn[s + 1] - f, r = F->rp[s + 1] - F->rp[s];
        const int32_t *R = F->rows + F->rp[s];
        const double *P = F->PL + E * F->pp[s];
        const double *br = xr + f * NR, *bi = CPLX ? xi + f * NR : NULL;
        for (int64_t q = 1; q < w + r; q++) {
            const int64_t m = q < w ? q : w;
            const double *l = P + E * q * w;
            v4 ar[2], ai[2], as[2], bs[2];
            for (int v = 0; v < NV; v++) {
                ar[v] = BC(0.0); ai[v] = BC(0.0); as[v] = BC(0.0); bs[v] = BC(0.0);
            }
            int64_t c = 0;
            for (; c + 1 < m; c += 2) {
                const v4 a0 = BC(l[E * c]), a1 = BC(l[E * (c + 1)]);
                for (int v = 0; v < NV; v++) {
                    const v4 u0 = LD(br + c * NR + 4 * v), u1 = LD(br + (c + 1) * NR + 4 * v);
                    ar[v] += a0 * u0;
                    as[v] += a1 * u1;
                    if (CPLX) {
                        const v4 b0 = BC(l[2 * c + 1]), b1 = BC(l[2 * c + 3]);
                        const v4 z0 = LD(bi + c * NR + 4 * v), z1 = LD(bi + (c + 1) * NR + 4 * v);
                        ar[v] -= b0 * z0;
                        as[v] -= b1 * z1;
                        ai[v] += a0 * z0 + b0 * u0;
                        bs[v] += a1 * z1 + b1 * u1;
                    }
                }
            }
            if (c < m) {
                const v4 a0 = BC(l[E * c]);
                for (int v = 0; v < NV; v++) {
                    const v4 u0 = LD(br + c * NR + 4 * v);
                    ar[v] += a0 * u0;
                    if (CPLX) {
                        const v4 b0 = BC(l[2 * c + 1]);
                        const v4 z0 = LD(bi + c * NR + 4 * v);
                        ar[v] -= b0 * z0;
                        ai[v] += a0 * z0 + b0 * u0;
                    }
                }
            }
            const int64_t t = q < w ? f + q : R[q - w];
            for (int v = 0; v < NV; v++) {
                ST(xr + t * NR + 4 * v, LD(xr + t * NR + 4 * v) - (ar[v] + as[v]));
                if (CPLX)
                    ST(xi + t * NR + 4 * v, LD(xi + t * NR + 4 * v) - (ai[v] + bs[v]));
            }
        }
    }
    for (int64_t s = F->ns - 1; s >= 0; s--) {
        const int64_t f = F->sn[s], w = F->sn[s + 1] - f, r = F->rp[s + 1] - F->rp[s];
        const int32_t *R = F->rows + F->rp[s];
        const double *P = F->PU + E * F->pp[s];
        double *br = xr + f * NR, *bi = CPLX ? xi + f * NR : NULL;
        for (int64_t q = w + r - 1; q >= 0; q--) {
            const int64_t t = q < w ? f + q : R[q - w];
            v4 yr[2], yi[2];
            if (q < w) {
                /* every U[t, t'] x_t' with t' > t is subtracted by now: x_t is final */
                const v4 dr = BC(F->dinv[E * t]);
                for (int v = 0; v < NV; v++) {
                    const v4 x = LD(xr + t * NR + 4 * v);
                    if (CPLX) {
                        const v4 di = BC(F->dinv[2 * t + 1]);
                        const v4 z = LD(xi + t * NR + 4 * v);
                        ST(xr + t * NR + 4 * v, dr * x - di * z);
                        ST(xi + t * NR + 4 * v, dr * z + di * x);
                    } else {
                        ST(xr + t * NR + 4 * v, dr * x);
                    }
                }
            }
            const int64_t m = q < w ? q : w;
            if (m == 0)
                continue;
            for (int v = 0; v < NV; v++) {
                yr[v] = LD(xr + t * NR + 4 * v);
                if (CPLX)
                    yi[v] = LD(xi + t * NR + 4 * v);
            }
            const double *u = P + E * q * w;
            for (int64_t c = 0; c < m; c++) {
                const v4 a = BC(u[E * c]);
                for (int v = 0; v < NV; v++) {
                    v4 x = LD(br + c * NR + 4 * v);
                    x -= a * yr[v];
                    if (CPLX) {
                        const v4 b = BC(u[2 * c + 1]);
                        v4 z = LD(bi + c * NR + 4 * v);
                        x += b * yi[v];
                        z -= a * yi[v] + b * yr[v];
                        ST(bi + c * NR + 4 * v, z);
                    }
                    ST(br + c * NR + 4 * v, x);
                }
            }
        }
    }
}

typedef void (*kernel)(const Factor *, double *, double *);

#define INSTANCES(SUFFIX, ATTR)                                                              \
    ATTR static void c4_##SUFFIX(const Factor *F, double *a, double *b) { lu_solve(F, a, b, 1, 1); } \
    ATTR static void c8_##SUFFIX(const Factor *F, double *a, double *b) { lu_solve(F, a, b, 2, 1); } \
    ATTR static void r4_##SUFFIX(const Factor *F, double *a, double *b) { lu_solve(F, a, b, 1, 0); } \
    ATTR static void r8_##SUFFIX(const Factor *F, double *a, double *b) { lu_solve(F, a, b, 2, 0); }

INSTANCES(base, )
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define HAVE_AVX2_CLONE 1
INSTANCES(avx2, __attribute__((target("avx2,fma"))))
#endif

static int forced_portable = 0;    /* tests: run the portable build on an AVX2 machine */

static int use_avx2(void)
{
#ifdef HAVE_AVX2_CLONE
    static int cached = -1;
    if (forced_portable)
        return 0;
    if (cached < 0) {
        __builtin_cpu_init();
        cached = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    }
    return cached;
#else
    return 0;
#endif
}

static kernel pick(int cplx, int nv)
{
#ifdef HAVE_AVX2_CLONE
    if (use_avx2())
        return cplx ? (nv == 2 ? c8_avx2 : c4_avx2) : (nv == 2 ? r8_avx2 : r4_avx2);
#endif
    return cplx ? (nv == 2 ? c8_base : c4_base) : (nv == 2 ? r8_base : r4_base);
}

static int need(Py_buffer *b, Py_ssize_t bytes, const char *what)
{
    if (b->len < bytes) {
        PyErr_Format(PyExc_ValueError, "_trisolve: %s holds %zd bytes, needs %zd", what,
                     b->len, bytes);
        return 0;
    }
    return 1;
}

/* Whether the ends of solve()'s index arrays fit: n supernode columns from 0 to n (at least
 * one supernode unless n = 0), row and panel offsets from 0, `rows` as long as its last
 * offset, at most `panel` panel entries. O(1): check() adds the O(ns + |rows|) part. */
static int ends_fit(const Py_buffer *sn, const Py_buffer *rp, const Py_buffer *rows,
                    const Py_buffer *pp, Py_ssize_t n, Py_ssize_t panel)
{
    const Py_ssize_t ns = sn->len / 8 - 1;
    if (ns < 0 || n < 0 || (ns == 0 && n > 0) || rp->len < 8 * (ns + 1)
        || pp->len < 8 * (ns + 1))
        return 0;
    const int64_t *S = sn->buf, *RP = rp->buf, *PP = pp->buf;
    return S[0] == 0 && S[ns] == n && RP[0] == 0 && PP[0] == 0 && PP[ns] <= panel
           && rows->len >= 4 * RP[ns];
}

/* solve(sn, rp, rows, pp, PL, PU, dinv, x, n, nrhs, complex): x holds nrhs columns of n
 * entries each, one after the other (a Fortran-ordered block), overwritten by A^-1 x. */
static PyObject *trisolve_solve(PyObject *self, PyObject *args)
{
    Py_buffer sn, rp, rows, pp, PL, PU, dinv, x;
    Py_ssize_t n, nrhs;
    int cplx;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*w*nnp", &sn, &rp, &rows, &pp, &PL, &PU, &dinv,
                          &x, &n, &nrhs, &cplx))
        return NULL;
    PyObject *result = NULL;
    const Py_ssize_t E = cplx ? 2 : 1;
    const Py_ssize_t ns = sn.len / 8 - 1;
    const Py_ssize_t panel = (PL.len < PU.len ? PL.len : PU.len) / (8 * E);
    if (nrhs < 0 || !ends_fit(&sn, &rp, &rows, &pp, n, panel)) {
        PyErr_SetString(PyExc_ValueError, "_trisolve: inconsistent supernode arrays");
        goto done;
    }
    if (!need(&dinv, 8 * E * n, "dinv") || !need(&x, 8 * E * n * nrhs, "x"))
        goto done;
    Factor F = {ns, sn.buf, rp.buf, pp.buf, rows.buf, PL.buf, PU.buf, dinv.buf};
    double *X = x.buf;
    int failed = 0;
    Py_BEGIN_ALLOW_THREADS
    double *work = malloc(sizeof(double) * (size_t)(E * n * 8 + 1));
    if (work == NULL) {
        failed = 1;
    } else {
        double *wr = work, *wi = cplx ? work + n * 8 : NULL;
        for (Py_ssize_t j0 = 0; j0 < nrhs;) {
            /* chunks of 8 columns; a last chunk of 1-4 runs 4 wide, of 5-7 8 wide */
            const Py_ssize_t width = nrhs - j0 > 4 ? 8 : 4;
            const Py_ssize_t k1 = nrhs - j0 < width ? nrhs - j0 : width;
            /* columns j0.. into row-major planes, zero padding beyond nrhs */
            for (Py_ssize_t i = 0; i < n; i++)
                for (Py_ssize_t k = 0; k < width; k++) {
                    const double *col = X + E * n * (j0 + k);
                    wr[i * width + k] = k < k1 ? col[E * i] : 0.0;
                    if (cplx)
                        wi[i * width + k] = k < k1 ? col[2 * i + 1] : 0.0;
                }
            pick(cplx, width == 8 ? 2 : 1)(&F, wr, wi);
            for (Py_ssize_t k = 0; k < k1; k++) {
                double *col = X + E * n * (j0 + k);
                for (Py_ssize_t i = 0; i < n; i++) {
                    col[E * i] = wr[i * width + k];
                    if (cplx)
                        col[2 * i + 1] = wi[i * width + k];
                }
            }
            j0 += k1;
        }
        free(work);
    }
    Py_END_ALLOW_THREADS
    if (failed) {
        PyErr_NoMemory();
        goto done;
    }
    result = Py_None;
    Py_INCREF(result);
done:
    PyBuffer_Release(&sn); PyBuffer_Release(&rp); PyBuffer_Release(&rows);
    PyBuffer_Release(&pp); PyBuffer_Release(&PL); PyBuffer_Release(&PU);
    PyBuffer_Release(&dinv); PyBuffer_Release(&x);
    return result;
}

/* supernodes(indptr, indices, n, out): the supernodes of a unit lower factor L in CSC
 * (int32, the diagonal first in each column): column j + 1 joins column j's supernode where
 * L[:, j] lists j, j + 1 and then the rows of L[:, j + 1] after its diagonal, in the same
 * order (SuperLU lists a supernode's rows alike in all its columns: the fundamental
 * supernodes, up to SuperLU's own splitting). Writes their first columns and n to out;
 * returns their number. */
static PyObject *trisolve_supernodes(PyObject *self, PyObject *args)
{
    Py_buffer ip, ix, out;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "y*y*nw*", &ip, &ix, &n, &out))
        return NULL;
    PyObject *result = NULL;
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "_trisolve: bad sizes");
        goto done;
    }
    if (!need(&ip, 4 * (n + 1), "indptr") || !need(&out, 8 * (n + 1), "out"))
        goto done;
    const int32_t *P = ip.buf, *I = ix.buf;
    int64_t *S = out.buf;
    /* every column non-empty and inside indices, before any of them is read */
    int bad = P[0] != 0 || ix.len < 4 * (Py_ssize_t)P[n];
    for (Py_ssize_t j = 0; j < n && !bad; j++)
        bad = P[j + 1] <= P[j];
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "_trisolve: bad CSC arrays");
        goto done;
    }
    int64_t ns = 0;
    for (Py_ssize_t j = 0; j < n; j++) {
        if (I[P[j]] != j) {
            PyErr_Format(PyExc_ValueError, "_trisolve: column %zd lacks its diagonal", j);
            goto done;
        }
        int join = 0;
        if (j > 0) {
            const int32_t a = P[j - 1], b = P[j];
            const int32_t cnt = b - a, next = P[j + 1] - b;
            if (cnt == next + 1 && cnt > 1 && I[a + 1] == j)
                join = memcmp(I + a + 1, I + b, sizeof(int32_t) * (size_t)next) == 0;
        }
        if (!join)
            S[ns++] = j;
    }
    S[ns] = n;
    result = PyLong_FromLongLong(ns);
done:
    PyBuffer_Release(&ip); PyBuffer_Release(&ix); PyBuffer_Release(&out);
    return result;
}

/* scatter(Lp, Li, Lx, Rp, Ri, Rx, sn, pp, n, complex, PL, PU, diag): the panels from L in
 * CSC and U in CSR (its rows: scipy's U.tocsr()), int32, in any order within a column or
 * row except L's diagonal first (as SuperLU exports them: sorting would cost more than the
 * rest). Column f of a supernode holds all its panel rows, so slot[t] = the panel row of t
 * places both L's columns and U's rows; U's pattern must be that of L^T (checked: every
 * entry of U's row i must hit a panel row at or below i, and the counts agree). Returns
 * False if not (the panels are then partly filled). */
static PyObject *trisolve_scatter(PyObject *self, PyObject *args)
{
    Py_buffer Lp, Li, Lx, Up, Ui, Ux, sn, pp, PL, PU, dg;
    Py_ssize_t n;
    int cplx;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*y*npw*w*w*", &Lp, &Li, &Lx, &Up, &Ui, &Ux, &sn,
                          &pp, &n, &cplx, &PL, &PU, &dg))
        return NULL;
    PyObject *result = NULL;
    int64_t *slot = NULL, *stamp = NULL, *mark = NULL;
    const Py_ssize_t E = cplx ? 2 : 1;
    const Py_ssize_t ns = sn.len / 8 - 1;
    if (n < 0 || ns < 0) {
        PyErr_SetString(PyExc_ValueError, "_trisolve: bad sizes");
        goto done;
    }
    if (!need(&Lp, 4 * (n + 1), "Lp") || !need(&Up, 4 * (n + 1), "Up")
        || !need(&sn, 8 * (ns + 1), "sn") || !need(&pp, 8 * (ns + 1), "pp")
        || !need(&dg, 8 * E * n, "diag"))
        goto done;
    const int32_t *lp = Lp.buf, *li = Li.buf, *up = Up.buf, *ui = Ui.buf;
    const double *lx = Lx.buf, *ux = Ux.buf;
    const int64_t *S = sn.buf, *PP = pp.buf;
    double *pl = PL.buf, *pu = PU.buf, *diag = dg.buf;
    if (lp[n] != up[n] || !need(&Li, 4 * (Py_ssize_t)lp[n], "Li")
        || !need(&Lx, 8 * E * (Py_ssize_t)lp[n], "Lx") || !need(&Ui, 4 * (Py_ssize_t)up[n], "Ui")
        || !need(&Ux, 8 * E * (Py_ssize_t)up[n], "Ux") || S[0] != 0 || S[ns] != n
        || !need(&PL, 8 * E * PP[ns], "PL") || !need(&PU, 8 * E * PP[ns], "PU")) {
        if (!PyErr_Occurred())
            result = Py_False, Py_INCREF(result);
        goto done;
    }
    slot = malloc(sizeof(int64_t) * (size_t)(n + 1));
    stamp = malloc(sizeof(int64_t) * (size_t)(n + 1));
    mark = malloc(sizeof(int64_t) * (size_t)(n + 1));
    if (slot == NULL || stamp == NULL || mark == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    int agree = 1;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t t = 0; t < n; t++)
        stamp[t] = mark[t] = -1;
    for (Py_ssize_t s = 0; s < ns && agree; s++) {
        const int64_t f = S[s], w = S[s + 1] - f;
        if (w < 1 || S[s + 1] > n || lp[f + 1] < lp[f] || lp[f + 1] - lp[f] < w) {
            agree = 0;
            break;
        }
        const int64_t rows = lp[f + 1] - lp[f];
        /* column f: rows f .. f + w - 1 in order, then distinct rows below the supernode
           (a triangular factor; a repeated row would leave a panel entry unwritten) */
        for (int32_t p = lp[f]; p < lp[f + 1]; p++) {
            const int32_t t = li[p];
            const int64_t q = p - lp[f];
            if (q < w ? t != f + q : (t < S[s + 1] || t >= n || stamp[t] == s)) {
                agree = 0;
                break;
            }
            slot[t] = q;
            stamp[t] = s;
        }
        for (int64_t c = 0; c < w && agree; c++) {
            const int64_t j = f + c;
            /* column j of L: the panel rows c, c + 1, ... in column f's order */
            if (lp[j + 1] - lp[j] != rows - c) {
                agree = 0;
                break;
            }
            for (int32_t p = lp[j]; p < lp[j + 1]; p++) {
                if (li[p] != li[lp[f] + c + (p - lp[j])]) {
                    agree = 0;
                    break;
                }
                const int64_t at = PP[s] + (c + (p - lp[j])) * w + c;
                for (Py_ssize_t e = 0; e < E; e++)
                    pl[E * at + e] = lx[E * p + e];
            }
            /* row j of U */
            if (up[j + 1] - up[j] != rows - c) {
                agree = 0;
                break;
            }
            for (int32_t p = up[j]; p < up[j + 1]; p++) {
                const int32_t t = ui[p];
                if (t < 0 || t >= n || stamp[t] != s || slot[t] < c || mark[t] == j) {
                    agree = 0;
                    break;
                }
                mark[t] = j;                    /* no column twice in U's row j */
                const int64_t at = PP[s] + slot[t] * w + c;
                for (Py_ssize_t e = 0; e < E; e++)
                    pu[E * at + e] = ux[E * p + e];
                if (t == j)
                    for (Py_ssize_t e = 0; e < E; e++)
                        diag[E * j + e] = ux[E * p + e];
            }
        }
    }
    Py_END_ALLOW_THREADS
    result = agree ? Py_True : Py_False;
    Py_INCREF(result);
done:
    free(slot);
    free(stamp);
    free(mark);
    PyBuffer_Release(&Lp); PyBuffer_Release(&Li); PyBuffer_Release(&Lx);
    PyBuffer_Release(&Up); PyBuffer_Release(&Ui); PyBuffer_Release(&Ux);
    PyBuffer_Release(&sn); PyBuffer_Release(&pp); PyBuffer_Release(&PL);
    PyBuffer_Release(&PU); PyBuffer_Release(&dg);
    return result;
}

/* check(sn, rp, rows, pp, n, panel): whether the arrays solve() trusts describe panels that
 * fit (first columns increasing from 0 to n, row offsets and panel offsets increasing, each
 * panel (w + r) x w entries, every row below a supernode in [its end, n), at most `panel`
 * entries in all). SupernodalLU checks them once, so a solve need not. */
static PyObject *trisolve_check(PyObject *self, PyObject *args)
{
    Py_buffer sn, rp, rows, pp;
    Py_ssize_t n, panel;
    if (!PyArg_ParseTuple(args, "y*y*y*y*nn", &sn, &rp, &rows, &pp, &n, &panel))
        return NULL;
    const Py_ssize_t ns = sn.len / 8 - 1;
    int ok = ends_fit(&sn, &rp, &rows, &pp, n, panel);
    if (ok) {
        const int64_t *S = sn.buf, *RP = rp.buf, *PP = pp.buf;
        const int32_t *R = rows.buf;
        for (Py_ssize_t s = 0; s < ns && ok; s++) {
            const int64_t w = S[s + 1] - S[s], r = RP[s + 1] - RP[s];
            ok = w >= 1 && r >= 0 && PP[s + 1] - PP[s] == (w + r) * w;
            for (int64_t k = RP[s]; k < RP[s + 1] && ok; k++)
                ok = R[k] >= S[s + 1] && R[k] < n;
        }
    }
    PyBuffer_Release(&sn); PyBuffer_Release(&rp); PyBuffer_Release(&rows);
    PyBuffer_Release(&pp);
    return PyBool_FromLong(ok);
}

static PyObject *trisolve_simd(PyObject *self, PyObject *noargs)
{
    return PyUnicode_FromString(use_avx2() ? "avx2+fma" : "portable");
}

static PyObject *trisolve_force_portable(PyObject *self, PyObject *args)
{
    int flag;
    if (!PyArg_ParseTuple(args, "p", &flag))
        return NULL;
    const int before = forced_portable;
    forced_portable = flag;
    return PyBool_FromLong(before);
}

static PyMethodDef methods[] = {
    {"solve", trisolve_solve, METH_VARARGS, "x <- U^-1 L^-1 x on the supernodal panels."},
    {"supernodes", trisolve_supernodes, METH_VARARGS, "Fundamental supernodes of L (CSC)."},
    {"scatter", trisolve_scatter, METH_VARARGS, "The panels of L (CSC) and U (CSR)."},
    {"check", trisolve_check, METH_VARARGS, "Whether solve()'s index arrays fit."},
    {"simd", trisolve_simd, METH_NOARGS, "The instruction set the solves use."},
    {"force_portable", trisolve_force_portable, METH_VARARGS,
     "Use the portable build even where AVX2 is (for tests); returns the previous setting."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_trisolve",
                                    "Supernodal triangular solves (see quantum.trisolve).", -1,
                                    methods};

PyMODINIT_FUNC PyInit__trisolve(void) { return PyModule_Create(&module); }
