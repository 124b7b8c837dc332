import numpy as np

from text2room.method.masks import clean_mask


def test_small_holes_telea_large_dilated_border_kept():
    H, W = 64, 64
    img = np.zeros((H, W, 3), np.float32)
    img[:, :, 0] = np.linspace(0, 1, W)[None]
    mask = np.zeros((H, W), bool)
    mask[10, 10] = True  # a 1-pixel hole: small
    mask[30:40, 30:40] = True  # a 10x10 hole: large
    mask[0, 50:60] = True  # a hole on the border row
    c = clean_mask(mask, img, dilate_iterations=1)
    # the small hole is not inpainted by the model but filled by Telea from its neighbours
    assert not c.inpaint_mask[10, 10] and c.small_holes[10, 10]
    assert abs(c.image[10, 10, 0] - img[10, 10, 0]) < 0.05
    # the large hole: eroded by 1 (3x3) then dilated by 3 (7x7) -> grows by 2 pixels each side
    ys, xs = np.nonzero(c.inpaint_mask[20:50, 20:50])
    assert ys.min() + 20 == 28 and ys.max() + 20 == 41 and xs.min() + 20 == 28 and xs.max() + 20 == 41
    # border row keeps its rendered values
    np.testing.assert_array_equal(c.inpaint_mask[0], mask[0])
    np.testing.assert_array_equal(c.inpaint_mask[:, 0], mask[:, 0])
    # every unobserved pixel is either inpainted or Telea-filled
    assert (c.inpaint_mask | c.small_holes)[mask].all()


def test_five_dilations_and_filled_islands():
    H, W = 96, 96
    mask = np.zeros((H, W), bool)
    mask[20:70, 20:70] = True
    mask[40:50, 40:50] = False  # an observed island inside the hole
    c = clean_mask(mask, np.zeros((H, W, 3), np.float32), dilate_iterations=5)
    assert c.inpaint_mask[40:50, 40:50].all()  # the enclosed island is filled
    # eroded by 1, dilated by 5 * 3 = 15: grows by 14 pixels
    ys, xs = np.nonzero(c.inpaint_mask)
    assert ys.min() == 20 - 14 and ys.max() == 69 + 14


def test_full_mask_stays_full():
    mask = np.ones((32, 32), bool)
    c = clean_mask(mask, np.zeros((32, 32, 3), np.float32), dilate_iterations=5)
    assert c.inpaint_mask.all() and not c.small_holes.any()


def test_fill_holes_is_scipys_binary_fill_holes():
    from scipy import ndimage

    from text2room.method.masks import fill_holes

    rng = np.random.default_rng(0)
    for _ in range(100):
        h, w = rng.integers(1, 60, 2)
        m = rng.uniform(size=(h, w)) < rng.uniform(0.2, 0.8)
        assert np.array_equal(fill_holes(m), ndimage.binary_fill_holes(m))
