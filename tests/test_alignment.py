import numpy as np
import pytest

from text2room.alignment import align_depth, fit_scale_shift, harmonic_correction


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


def test_seam_error_measures_the_jump_at_the_border():
    from text2room.alignment import seam_error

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
