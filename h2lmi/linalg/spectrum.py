"""Spectra of the follower block ``L1``: all eigenvalues, or the extreme two.

All eigenvalues (the exact per-mode H2 cost needs them) come from a dense
symmetric eigensolver, or, when a reverse Cuthill-McKee ordering gives
``L1`` a narrow band (rings, grids, paths), from LAPACK's banded solver,
which is several times faster at ``M = 10^4``.

The extreme eigenvalues ``l_1`` and ``l_M`` of huge sparse graphs come from
iterative solvers that only multiply by ``L1`` (no dense ``M x M`` matrix):

1. Plain Lanczos without restarts (:func:`lanczos_extreme`). ARPACK's
   restarted Lanczos (``scipy.sparse.linalg.eigsh``) stalls on spectra that
   cluster at the ends (the top of a grid's spectrum has relative gaps of
   ``1e-6`` at ``M = 10^6``); the unrestarted
   recurrence needs only ``O(sqrt(spread / gap))`` products and three
   vectors of memory, and was faster than ARPACK on every graph family
   tried (``benchmarks/graph_bounds.py``).
2. If Lanczos has not converged in ``LANCZOS_STEPS`` steps: ARPACK's
   shift-invert mode (a sparse LU; cheap on low-fill graphs such as paths,
   grids and trees, hopeless on expanders, which is why it comes second),
   around 0 for ``l_1`` and just above the Gershgorin bound for ``l_M``.
"""

from __future__ import annotations

import functools
import glob
import os

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from ..errors import NumericalError

__all__ = ["all_eigenvalues", "dense_eigenvalues", "TWO_STAGE_MIN",
           "extreme_eigenvalue", "lanczos_extreme",
           "bandwidth_ordering", "low_fill", "eigenvalues_below"]

#: Use the banded solver when the reordered bandwidth is below M / BAND_RATIO.
BAND_RATIO = 25
_TOL = 1e-10
#: Unrestarted Lanczos steps before falling back to shift-invert.
LANCZOS_STEPS = 4000


def bandwidth_ordering(L1):
    """Reverse Cuthill-McKee permutation of the symmetric ``L1`` and the
    bandwidth it achieves."""
    A = sp.csr_array(L1)
    perm = csgraph.reverse_cuthill_mckee(sp.csr_matrix(A), symmetric_mode=True)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    coo = A.tocoo()
    b = int(np.abs(inv[coo.row] - inv[coo.col]).max(initial=0))
    return perm, b


def low_fill(L1):
    """True when a sparse LU of ``L1 - sigma I`` is cheap: a narrow band
    after reverse Cuthill-McKee (paths, rings, grids: bandwidth at most
    ``4 sqrt(M)``) or a near-tree (at most ``4 sqrt(M)`` independent cycles,
    ``#edges - M + 1``: a minimum-degree ordering eliminates the tree parts
    without fill and leaves a small core)."""
    A = sp.csr_array(L1)
    n = A.shape[0]
    edges = (A.nnz - n) / 2          # off-diagonal pairs (every diagonal is > 0)
    if edges - n + 1 <= 4 * np.sqrt(n):
        return True
    return bandwidth_ordering(A)[1] <= 4 * np.sqrt(n)


def eigenvalues_below(L1, sigma):
    """The number of eigenvalues of the symmetric ``L1`` below ``sigma``
    (Sylvester's law of inertia on ``L1 - sigma I = L D L^T``).

    A sparse LU with a symmetric minimum-degree permutation and diagonal
    pivots only (``diag_pivot_thresh=0``), so ``U = D L^T`` and the signs of
    ``diag(U)`` are the inertia. Used on low-fill graphs (:func:`low_fill`)
    to prove an enclosure of the spectrum; ``None`` when the factorisation
    cannot be used as a proof (a row permutation other than the column
    one, a zero or non-finite pivot).

    The count is exact for ``L1 - sigma I + Delta`` with ``||Delta||``
    within a small multiple of ``eps ||L1||`` (LDL^T without pivoting is
    backward stable on definite matrices), so callers keep ``sigma`` that
    far from the eigenvalue they bound.
    """
    A = sp.csc_matrix(sp.csr_array(L1))
    n = A.shape[0]
    try:
        lu = spla.splu(A - sigma * sp.eye(n, format="csc"),
                       permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:                     # exactly singular
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        return None
    return int(np.count_nonzero(d < 0))


def all_eigenvalues(L1, *, method="auto"):
    """All eigenvalues of the symmetric sparse ``L1`` in ascending order.

    Parameters
    ----------
    L1 : sparse array, shape (M, M)
    method : {"auto", "dense", "banded"}
        ``"auto"`` takes the banded solver when the reverse Cuthill-McKee
        bandwidth is below ``M / BAND_RATIO`` (and ``M > 500``).

    Returns
    -------
    ndarray, shape (M,)
    """
    M = L1.shape[0]
    if method not in ("auto", "dense", "banded"):
        raise ValueError(f"unknown method {method!r}")
    if method != "dense" and (method == "banded" or M > 500):
        perm, b = bandwidth_ordering(L1)
        if method == "banded" or b * BAND_RATIO < M:
            A = sp.csr_array(L1)[perm][:, perm]
            band = np.zeros((b + 1, M))
            for k in range(b + 1):
                band[k, :M - k] = A.diagonal(-k)
            return sla.eigvals_banded(band, lower=True, check_finite=False)
    return dense_eigenvalues(sp.csr_array(L1).toarray(order="F"))


#: From this size on the two-stage driver is used when it is available: it
#: is faster than ``evr`` from about there on (benchmarks/dense_eigenvalues.py).
TWO_STAGE_MIN = 3000


def dense_eigenvalues(A, *, driver="auto"):
    """Eigenvalues of a dense symmetric matrix in ascending order.

    Parameters
    ----------
    A : (M, M) ndarray
        Overwritten.
    driver : {"auto", "evr", "2stage"}
        ``"evr"``: scipy's fastest exposed driver (MRRR). ``"2stage"``:
        LAPACK's ``dsyevd_2stage`` (two-stage tridiagonal reduction,
        eigenvalues only), which scipy does not expose; it is called in the
        OpenBLAS that scipy's wheels bundle. ``"auto"``: ``"2stage"`` from
        :data:`TWO_STAGE_MIN` when that library is found, else ``"evr"``.

    Raises
    ------
    ValueError
        ``driver="2stage"`` where the two-stage routine is not available.
    NumericalError
        The two-stage routine reports a failure (its convergence check).
    """
    if driver not in ("auto", "evr", "2stage"):
        raise ValueError(f"unknown driver {driver!r}")
    M = A.shape[0]
    routine = _two_stage() if driver != "evr" else None
    if driver == "2stage" and routine is None:
        raise ValueError("LAPACK's dsyevd_2stage is not available in this "
                         "scipy build")
    if routine is not None and (driver == "2stage" or M >= TWO_STAGE_MIN):
        a = np.asfortranarray(A, dtype=np.float64)
        w = np.empty(M)
        info = routine(102, b"N", b"L", M, a.ctypes.data, max(M, 1), w.ctypes.data)
        if info != 0:   # A is overwritten: no silent fallback on its remains
            raise NumericalError(f"LAPACK's dsyevd_2stage failed on the "
                                 f"{M} x {M} L1 (info = {info})")
        return np.sort(w)
    return sla.eigvalsh(A, driver="evr", overwrite_a=True, check_finite=False)


@functools.cache
def _two_stage():
    """``LAPACKE_dsyevd_2stage`` of the OpenBLAS bundled with scipy (32-bit
    integers), or ``None`` when this scipy build has no such library."""
    import ctypes

    import scipy

    libdir = os.path.join(os.path.dirname(os.path.dirname(scipy.__file__)),
                          "scipy.libs")
    for path in sorted(glob.glob(os.path.join(libdir, "libscipy_openblas-*.so"))):
        try:
            f = ctypes.CDLL(path).scipy_LAPACKE_dsyevd_2stage
        except (OSError, AttributeError):
            continue
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_int, ctypes.c_char, ctypes.c_char, ctypes.c_int,
                      ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
        return f
    return None


def lanczos_extreme(A, *, smallest, tol=_TOL, max_steps=20000, check_every=20,
                    seed=0):
    """Extreme eigenvalue of a symmetric operator by unrestarted Lanczos.

    No reorthogonalisation: in floating point the extreme Ritz value still
    converges to the extreme eigenvalue (Paige); lost orthogonality only
    produces spurious copies of converged values, which do not matter here.

    Parameters
    ----------
    A : sparse array or LinearOperator, shape (n, n)
    smallest : bool
    tol : float
        Stop when the Ritz residual estimate ``beta_k |s_k|`` is below
        ``tol |theta| + 64 eps ||T_k||``.
    max_steps : int
    check_every : int
        Steps between tridiagonal eigen-solves.
    seed : int
        Seed of the random start vector (results are reproducible).

    Returns
    -------
    theta : float
        The eigenvalue.
    residual : float
        The final residual estimate.
    steps : int

    Raises
    ------
    NumericalError
        No convergence within ``max_steps``.
    """
    n = A.shape[0]
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n)
    v /= np.linalg.norm(v)
    v_prev = np.zeros(n)
    alphas, betas = [], []
    beta = 0.0
    eps = np.finfo(float).eps
    for k in range(1, min(max_steps, n) + 1):
        w = A @ v
        alpha = float(v @ w)
        w -= alpha * v
        w -= beta * v_prev
        beta_next = float(np.linalg.norm(w))
        alphas.append(alpha)
        done = beta_next <= eps * max(abs(alpha), 1.0) or k == min(max_steps, n)
        if done or k % check_every == 0:
            i = 0 if smallest else k - 1
            th, s = sla.eigh_tridiagonal(np.array(alphas), np.array(betas),
                                         select="i", select_range=(i, i))
            theta, res = float(th[0]), beta_next * abs(float(s[-1, 0]))
            scale = max(float(np.abs(alphas).max()), max(betas, default=0.0))
            if res <= tol * abs(theta) + 64 * eps * scale or beta_next == 0.0:
                return theta, res, k
            if done:
                break
        betas.append(beta_next)
        v_prev, v = v, w / beta_next
        beta = beta_next
    raise NumericalError(f"Lanczos did not converge to the "
                         f"{'smallest' if smallest else 'largest'} eigenvalue "
                         f"of L1 in {k} steps")


def extreme_eigenvalue(L1, *, smallest, tol=_TOL):
    """``l_1`` (``smallest=True``) or ``l_M`` of the sparse symmetric
    positive definite ``L1`` without a dense matrix.

    See the module docstring for the solvers. For ``l_1`` on graphs whose
    reverse Cuthill-McKee bandwidth is at most ``4 sqrt(M)`` (rings, paths,
    grids: small separators, so a sparse LU is cheap, while the bottom of
    their spectrum clusters and Lanczos is slow) shift-invert is tried
    first, and on near-trees (:func:`low_fill`) too.
    """
    A = sp.csr_array(L1)
    n = A.shape[0]
    if smallest and n > 1000 and low_fill(A):
        try:
            return _shift_invert(A, tol, smallest=True)
        except NumericalError:  # pragma: no cover  (fall back to Lanczos)
            pass
    try:
        return lanczos_extreme(A, smallest=smallest, tol=tol,
                               max_steps=LANCZOS_STEPS)[0]
    except NumericalError:
        pass
    return _shift_invert(A, tol, smallest=smallest)


def _shift_invert(A, tol, *, smallest):
    """Shift-invert Lanczos: around 0 for ``l_1``; for ``l_M`` around a
    shift just above the Gershgorin bound (``L1 - sigma I`` negative
    definite), which converges when that bound is nearly tight (paths)."""
    n = A.shape[0]
    if smallest:
        sigma = 0.0
    else:
        d = A.diagonal()
        radius = np.asarray(abs(A).sum(axis=1)).ravel() - np.abs(d)
        ub = float((d + radius).max())
        sigma = ub * (1 + 1e-4) + 1e-12
    try:
        # a symmetric fill-reducing ordering (COLAMD, eigsh's default, is
        # about three times slower on grids)
        lu = spla.splu(sp.csc_matrix(A - sigma * sp.eye_array(n, format="csc")),
                       permc_spec="MMD_AT_PLUS_A")
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
        val = spla.eigsh(sp.csc_array(A), k=1, sigma=sigma, which="LM", tol=tol,
                         OPinv=op, v0=np.random.default_rng(0).standard_normal(n),
                         return_eigenvectors=False)
    except (spla.ArpackNoConvergence, RuntimeError) as exc:
        raise NumericalError(f"sparse eigensolvers failed on L1 (Lanczos did "
                             f"not converge in {LANCZOS_STEPS} steps, "
                             f"shift-invert: {exc})") from None
    return float(val[0])
