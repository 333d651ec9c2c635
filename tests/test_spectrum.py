"""Spectra of L1: banded vs dense eigenvalues, and the sparse extreme
eigenvalue solvers against dense references (paths, grids, random graphs)."""

import numpy as np
import pytest
import scipy.sparse as sp

from h2lmi.linalg.spectrum import (
    _shift_invert,
    all_eigenvalues,
    bandwidth_ordering,
    extreme_eigenvalue,
    lanczos_extreme,
)
from h2lmi.model.generate import random_graph


def _family(name, M, seed=0):
    return random_graph(seed, followers=M, leaders=2, family=name).L1


@pytest.mark.parametrize("family", ["ring", "grid", "tree", "erdos-renyi", "star"])
def test_all_eigenvalues_banded_and_dense_agree(family):
    L1 = _family(family, 700)
    dense = np.linalg.eigvalsh(L1.toarray())
    for method in ("dense", "banded", "auto"):
        lam = all_eigenvalues(L1, method=method)
        assert np.all(np.diff(lam) >= 0)
        np.testing.assert_allclose(lam, dense, rtol=0, atol=1e-12 * dense[-1])


def test_auto_takes_the_band_only_when_narrow(monkeypatch):
    import scipy.linalg as sla

    ring = _family("ring", 1200)
    star = _family("star", 1200)
    assert bandwidth_ordering(ring)[1] <= 3
    assert bandwidth_ordering(star)[1] > 1200 / 25  # the hub touches everyone
    calls = []
    banded = sla.eigvals_banded
    monkeypatch.setattr(sla, "eigvals_banded",
                        lambda *a, **k: calls.append(1) or banded(*a, **k))
    all_eigenvalues(ring)
    assert calls == [1]
    all_eigenvalues(star)
    assert calls == [1]  # the star went to the dense solver


@pytest.mark.parametrize("family", ["ring", "grid", "tree", "erdos-renyi", "star"])
@pytest.mark.parametrize("smallest", [True, False])
def test_lanczos_matches_dense(family, smallest):
    L1 = _family(family, 1500, seed=3)
    lam = np.linalg.eigvalsh(L1.toarray())
    want = lam[0] if smallest else lam[-1]
    theta, res, steps = lanczos_extreme(L1, smallest=smallest)
    assert theta == pytest.approx(want, rel=1e-8, abs=1e-13 * lam[-1])
    assert res < 1e-8 * lam[-1]
    assert extreme_eigenvalue(L1, smallest=smallest) == pytest.approx(
        want, rel=1e-8, abs=1e-13 * lam[-1])


def test_shift_invert_matches_dense():
    L1 = _family("grid", 1600, seed=1)
    lam = np.linalg.eigvalsh(L1.toarray())
    assert _shift_invert(L1, 1e-10, smallest=True) == pytest.approx(lam[0], rel=1e-9)


def test_lanczos_reports_non_convergence():
    L1 = _family("ring", 2000)
    from h2lmi.errors import NumericalError
    with pytest.raises(NumericalError, match="did not converge"):
        lanczos_extreme(L1, smallest=True, max_steps=30)


def test_path_closed_form_spectrum_ends():
    """The Dirichlet path Laplacian: eigenvalues 2 - 2 cos(k pi / (M + 1))."""
    M = 5000
    L1 = sp.diags_array([-np.ones(M - 1), 2 * np.ones(M), -np.ones(M - 1)],
                        offsets=[-1, 0, 1], format="csr")
    k = np.array([1, M])
    exact = 2 - 2 * np.cos(k * np.pi / (M + 1))
    assert extreme_eigenvalue(L1, smallest=True) == pytest.approx(exact[0], rel=1e-8)
    assert extreme_eigenvalue(L1, smallest=False) == pytest.approx(exact[1], rel=1e-10)
    lam = all_eigenvalues(L1)
    exact_all = 2 - 2 * np.cos(np.arange(1, M + 1) * np.pi / (M + 1))
    np.testing.assert_allclose(lam, exact_all, rtol=0, atol=1e-12)


def test_two_stage_dense_driver_matches_evr():
    """LAPACK's dsyevd_2stage (called in the OpenBLAS scipy's wheels bundle)
    against scipy's evr on a random Laplacian; 'auto' falls back to evr below
    TWO_STAGE_MIN, and an unknown driver is refused."""
    import scipy.linalg as sla

    from h2lmi.linalg.spectrum import _two_stage, dense_eigenvalues
    from h2lmi.model.generate import random_graph
    L = random_graph(3, followers=400, leaders=2, family="erdos-renyi").L1_dense()
    ref = sla.eigvalsh(L)
    assert np.allclose(dense_eigenvalues(L.copy(), driver="auto"), ref,
                       rtol=0, atol=1e-12 * ref[-1])
    if _two_stage() is None:
        pytest.skip("this scipy build bundles no OpenBLAS with dsyevd_2stage")
    w = dense_eigenvalues(L.copy(), driver="2stage")
    assert np.all(np.diff(w) >= 0)
    assert np.abs(w - ref).max() <= 1e-12 * ref[-1]
    with pytest.raises(ValueError, match="driver"):
        dense_eigenvalues(L, driver="qr")
