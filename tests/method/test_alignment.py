import cv2
import numpy as np
import pytest
from scipy import sparse
from scipy.sparse import linalg as splinalg

from text2room.method.depth import _laplace
from text2room.method.depth.alignment import _line_fit, align_depth, fit_scale_shift, harmonic_correction


def scene_depth(h=64, w=80):
    jj, ii = np.meshgrid(np.linspace(0, 1, w), np.linspace(0, 1, h))
    return 1.5 + 2.0 * jj + 0.5 * np.sin(3 * ii)


def test_recovers_known_scale_and_shift():
    true = scene_depth()
    gamma, beta = 1.7, -0.05  # disparity' = (1/true - beta) / gamma  -> predicted depth
    predicted = 1.0 / ((1.0 / true - beta) / gamma)
    new = np.zeros(true.shape, bool)
    new[20:50, 30:70] = True
    rendered = np.where(new, 0.0, true)
    g, b = fit_scale_shift(predicted, rendered, ~new)
    assert g == pytest.approx(gamma, rel=1e-6) and b == pytest.approx(beta, abs=1e-8)
    out = align_depth(predicted, rendered, new, smooth_kernel=0)
    assert out.fitted
    np.testing.assert_allclose(out.depth, true, rtol=1e-5)
    # without alignment the prediction is far off
    assert np.abs(predicted[new] / true[new] - 1).max() > 0.3


def test_observed_depth_kept_and_positive():
    rng = np.random.default_rng(0)
    true = scene_depth()
    predicted = true * rng.uniform(0.5, 2.0)
    new = np.zeros(true.shape, bool)
    new[:, 40:] = True
    rendered = np.where(new, 0.0, true)
    out = align_depth(predicted, rendered, new)
    np.testing.assert_array_equal(out.depth[~new], true[~new].astype(np.float32))
    assert (out.depth > 0).all() and np.isfinite(out.depth).all()


def test_first_frame_uses_prediction():
    predicted = scene_depth()
    out = align_depth(predicted, np.zeros_like(predicted), np.ones(predicted.shape, bool))
    assert not out.fitted
    np.testing.assert_allclose(out.depth, predicted, rtol=1e-6)


def test_harmonic_zero_when_aligned_and_removes_smooth_warp():
    jj, ii = np.meshgrid(np.arange(80), np.arange(64))
    true = 1.0 / (0.3 + 0.002 * jj + 0.001 * ii)  # a plane: disparity is linear in the pixel coordinates
    new = np.zeros(true.shape, bool)
    new[16:48, 20:60] = True
    rendered = np.where(new, 0.0, true)
    # already aligned -> identical to least squares, correction exactly zero
    a = align_depth(true, rendered, new, method="harmonic", smooth_kernel=0)
    np.testing.assert_allclose(a.depth, true, rtol=1e-6)
    # a smooth (harmonic: linear) warp in disparity that no global scale/shift explains
    warp = 0.02 * (jj - 40) / 40.0 + 0.015 * (ii - 32) / 32.0
    predicted = 1.0 / (1.0 / true + warp)
    ls = align_depth(predicted, rendered, new, method="least_squares", smooth_kernel=0)
    hm = align_depth(predicted, rendered, new, method="harmonic", smooth_kernel=0)
    err_ls = np.abs(ls.depth[new] - true[new]).mean()
    err_hm = np.abs(hm.depth[new] - true[new]).mean()
    assert err_hm < 0.2 * err_ls
    assert err_hm < 1e-3


def test_harmonic_correction_interpolates_linear_function_exactly():
    h, w = 30, 40
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    f = 0.1 * jj - 0.05 * ii
    region = np.zeros((h, w), bool)
    region[5:25, 5:35] = True
    known = ~region
    c = harmonic_correction(f, known, region, eps=0.0)
    np.testing.assert_allclose(c[region], f[region], atol=1e-8)


def spsolve_correction(residual, known, region, eps=1e-6):
    """The harmonic correction's system assembled pixel by pixel and solved by scipy's spsolve (the solver the
    package used before its multigrid one)."""
    H, W = residual.shape
    c = np.zeros((H, W))
    c[known] = residual[known]
    unknown = region & ~known
    cells = list(zip(*np.nonzero(unknown), strict=True))
    index = {p: t for t, p in enumerate(cells)}
    rows, cols, vals, rhs = [], [], [], np.zeros(len(cells))
    for t, (i, j) in enumerate(cells):
        d = eps
        for ni, nj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if not (0 <= ni < H and 0 <= nj < W):
                continue  # Neumann at the image border
            if (ni, nj) in index:
                d += 1
                rows.append(t)
                cols.append(index[ni, nj])
                vals.append(-1.0)
            elif known[ni, nj]:
                d += 1
                rhs[t] += c[ni, nj]
        rows.append(t)
        cols.append(t)
        vals.append(d)
    if cells:
        A = sparse.csc_matrix((vals, (rows, cols)), shape=(len(cells), len(cells)))
        c[unknown] = splinalg.spsolve(A, rhs)
    return c


SOLVERS = {"banded": {"BAND_COST_LIMIT": float("inf")}, "multigrid": {"BAND_COST_LIMIT": -1.0},
           "default": {}, "fallback": {"BAND_COST_LIMIT": -1.0, "MAX_ITERATIONS": 2}}
"""Settings of ``method.depth._laplace`` that send every component to one solver (the fallback: SuperLU after
two multigrid iterations)."""


def no_fallback(D, F):
    raise AssertionError("the multigrid solve did not converge")


@pytest.fixture(params=list(SOLVERS))
def solver(request, monkeypatch):
    for name, value in SOLVERS[request.param].items():
        monkeypatch.setattr(_laplace, name, value)
    if request.param == "multigrid":
        monkeypatch.setattr(_laplace, "_sparse_solve", no_fallback)
    return request.param


def test_harmonic_correction_reproduces_a_linear_function_in_a_ring(solver):
    h, w = 96, 120
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    f = 0.3 + 0.004 * jj - 0.003 * ii  # harmonic, so the exact solution with eps = 0
    yy, xx = (ii - 48) / 40.0, (jj - 60) / 50.0
    region = (yy ** 2 + xx ** 2 < 1) & ~(yy ** 2 + xx ** 2 < 0.1)  # an annulus: two Dirichlet boundaries
    known = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~region
    known |= (yy ** 2 + xx ** 2 < 0.1)
    c = harmonic_correction(f, known, region, eps=0.0)
    np.testing.assert_allclose(c[region], f[region], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(c[known], f[known])
    assert (c[~region & ~known] == 0).all()


def random_masks(seed, h=80, w=100):
    """(residual, known, region) with new regions of every kind: blobs, single pixels, thin lines, regions on
    the image border, regions touching no known pixel, known pixels inside the region."""
    rng = np.random.default_rng(seed)
    blobs = cv2.GaussianBlur(rng.standard_normal((h, w)), (0, 0), 4 + 3 * (seed % 3))
    region = blobs > np.quantile(blobs, 0.5 + 0.1 * (seed % 4))
    region |= rng.random((h, w)) < 0.03
    region[rng.integers(h), :] = True
    region[:, rng.integers(w)] = True
    ring = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~region
    known = ring & (rng.random((h, w)) < 0.7)  # parts of the ring missing: some components see nothing
    known |= region & (rng.random((h, w)) < 0.002)
    residual = 0.05 * np.sin(np.arange(w) / 9.0)[None] + 0.03 * rng.standard_normal((h, w))
    return residual, known, region


@pytest.mark.parametrize("seed", range(8))
def test_harmonic_correction_matches_spsolve_on_random_regions(seed, solver):
    residual, known, region = random_masks(seed)
    ref = spsolve_correction(residual, known, region)
    c = harmonic_correction(residual, known, region)
    assert np.abs(c - ref).max() <= 1e-10  # (the documented bound: 1e-7 max|b| at eps = 1e-6)
    np.testing.assert_array_equal(c[known], residual[known])
    assert (c[~region & ~known] == 0).all()


def test_harmonic_correction_edge_cases(solver):
    rng = np.random.default_rng(1)
    residual = rng.uniform(-0.1, 0.1, (30, 40))
    none = np.zeros((30, 40), bool)
    # n == 0: no region, or a region that is all known
    known = rng.random((30, 40)) < 0.5
    np.testing.assert_array_equal(harmonic_correction(residual, known, none), np.where(known, residual, 0))
    np.testing.assert_array_equal(harmonic_correction(residual, known, known), np.where(known, residual, 0))
    # components that touch no known pixel are 0 (with and without eps)
    region = none.copy()
    region[5:15, 5:20] = True
    region[20:25, 30:38] = True
    known = none.copy()
    known[4, 5:20] = True  # only the first component has known neighbours
    for eps in (1e-6, 0.0):
        c = harmonic_correction(residual, known, region, eps=eps)
        assert (c[20:25, 30:38] == 0).all()
        assert np.abs(c[5:15, 5:20]).min() > 0
    # a single pixel between two known ones: their mean (eps = 0)
    region = none.copy()
    region[10, 10] = True
    known = none.copy()
    known[10, 9] = known[10, 11] = True
    c = harmonic_correction(residual, known, region, eps=0.0)
    assert c[10, 10] == pytest.approx((residual[10, 9] + residual[10, 11]) / 2, abs=1e-15)
    # the whole image but one known pixel: Neumann everywhere else, so the constant (eps = 0)
    known = none.copy()
    known[0, 0] = True
    c = harmonic_correction(residual, known, ~none, eps=0.0)
    np.testing.assert_allclose(c, residual[0, 0], rtol=0, atol=1e-9)
    # a region along the image border, known along its inner side
    region = none.copy()
    region[:, :12] = True
    known = none.copy()
    known[:, 12] = True
    np.testing.assert_allclose(harmonic_correction(residual, known, region),
                               spsolve_correction(residual, known, region), rtol=0, atol=1e-10)


def test_harmonic_correction_is_deterministic_and_bounded_on_a_large_region(monkeypatch):
    monkeypatch.setattr(_laplace, "_sparse_solve", no_fallback)
    rng = np.random.default_rng(3)
    blobs = cv2.GaussianBlur(rng.standard_normal((256, 256)), (0, 0), 12)
    region = blobs < np.quantile(blobs, 0.7)
    known = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~region
    residual = 0.1 * rng.random((256, 256))
    a = harmonic_correction(residual, known, region)
    assert a.tobytes() == harmonic_correction(residual.copy(), known.copy(), region.copy()).tobytes()
    assert np.abs(a - spsolve_correction(residual, known, region)).max() <= 1e-10
    assert a[region].min() >= -1e-12 and a[region].max() <= 0.1 + 1e-12  # (the maximum principle)


def test_harmonic_correction_solves_a_spiral_corridor(monkeypatch):
    """A long corridor defeats the multigrid's 2x2 aggregation: it gives up early, and SuperLU solves it."""
    n = 64
    wall = np.zeros((n, n), bool)
    lo, hi, k = 0, n, 0
    while hi - lo > 8:
        wall[lo:hi, lo] = wall[lo, lo:hi] = wall[lo:hi, hi - 1] = wall[hi - 1, lo:hi] = True
        if k % 2 == 0:
            wall[lo + 4:lo + 7, hi - 1] = False
        else:
            wall[hi - 7:hi - 4, lo] = False
        lo, hi, k = lo + 4, hi - 4, k + 1
    region = ~wall
    known = np.zeros((n, n), bool)
    known[n // 2, n // 2] = True
    known[0] = True
    region &= ~known
    residual = np.random.default_rng(0).uniform(0, 0.1, (n, n))
    ref = spsolve_correction(residual, known, region)
    fallbacks = []
    sparse_solve = _laplace._sparse_solve
    monkeypatch.setattr(_laplace, "_sparse_solve", lambda D, F: fallbacks.append(1) or sparse_solve(D, F))
    assert np.abs(harmonic_correction(residual, known, region) - ref).max() <= 1e-10
    assert fallbacks == [1]
    monkeypatch.setattr(_laplace, "BAND_COST_LIMIT", float("inf"))
    assert np.abs(harmonic_correction(residual, known, region) - ref).max() <= 1e-10


def test_seam_error_measures_the_jump_at_the_border():
    from text2room.method.depth.alignment import seam_error

    rendered = np.full((20, 20), 2.0)
    new = np.zeros((20, 20), bool)
    new[:, 10:] = True
    rendered[new] = 0
    depth = np.where(new, 2.2, 2.0)
    assert seam_error(depth, rendered, new) == pytest.approx(0.1)
    assert seam_error(np.full((20, 20), 2.0), rendered, new) == 0.0


def test_shift_prior_keeps_a_well_spread_fit_and_rescues_a_narrow_one():
    true = scene_depth()  # 1.5-4 m: observed disparities spread widely
    gamma, beta = 1.3, 0.04
    predicted = 1.0 / ((1.0 / true - beta) / gamma)
    obs = np.ones(true.shape, bool)
    g, b = fit_scale_shift(predicted, true, obs, shift_prior=0.003)
    assert g == pytest.approx(gamma, rel=0.01) and b == pytest.approx(beta, abs=0.005)
    # one wall at about 3 m seen through a 1 % smooth warp of the prediction; the new content is at 1.5 m
    jj, ii = np.meshgrid(np.linspace(0, 1, 80), np.linspace(0, 1, 64))
    wall = 3.0 + 0.05 * jj
    warped = 1.0 / ((1.0 / wall - beta) / gamma) * (1.0 + 0.01 * np.cos(2.5 * jj + 1.0))
    near_true = 1.5
    near_pred = 1.0 / ((1.0 / near_true - beta) / gamma)
    errors = {}
    for kappa in (0.0, 0.003):
        g, b = fit_scale_shift(warped, wall, np.ones(wall.shape, bool), shift_prior=kappa)
        errors[kappa] = abs(1.0 / (g / near_pred + b) / near_true - 1.0)
    assert errors[0.0] > 0.05  # the plain fit turns the warp into a wrong scale/shift pair
    assert errors[0.003] < 0.5 * errors[0.0]


def test_closed_form_line_fit_equals_lstsq():
    """The fit's closed form about the means gives numpy's least-squares answer, on spread and narrow data alike
    (a frame that sees one wall: disparities within 1 % of each other), and its minimum-norm answer when every x
    is the same."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(3, 50_000))
        x = rng.uniform(0.2, 2.0) * (1 + rng.uniform(0.001, 1.0) * rng.random(n))
        y = rng.uniform(0.5, 2) * x + rng.normal(0, 0.05) + rng.normal(0, 0.01, n)
        want = np.linalg.lstsq(np.stack([x, np.ones(n)], 1), y, rcond=None)[0]
        np.testing.assert_allclose(_line_fit(x, y), want, rtol=1e-9, atol=1e-12)
    x, y = np.full(40, 0.7), rng.random(40)
    np.testing.assert_allclose(_line_fit(x, y), np.linalg.lstsq(np.stack([x, np.ones(40)], 1), y, rcond=None)[0],
                               rtol=1e-12)
