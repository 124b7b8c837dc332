"""Inpainting-mask cleaning (supplement, 'Importance of Mask Dilation in Completion').

Masks are (H, W) bool, **True where a pixel is unobserved** (to be generated). Images are (H, W, 3) float32
RGB in [0, 1]. Steps: small holes (those that vanish under a 3x3 erosion) are filled with Telea's method;
the remaining holes are dilated with a 7x7 kernel (repeated: 5 times in the completion stage); the image
border keeps its rendered mask values; enclosed islands of the dilated mask are filled.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class CleanedMask:
    inpaint_mask: np.ndarray
    """(H, W) bool: pixels the inpainting model generates (eroded, dilated, border kept, filled)."""
    small_holes: np.ndarray
    """(H, W) bool: unobserved pixels filled by Telea instead of the model."""
    image: np.ndarray
    """(H, W, 3) float32: the rendered image with the small holes Telea-filled."""


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``mask`` with every region of False pixels that is not 4-connected to the image border
    set True (what ``scipy.ndimage.binary_fill_holes`` gives), from OpenCV's connected components (5x faster)."""
    n, found = cv2.connectedComponents((~mask).astype(np.uint8), connectivity=4)  # label 0: the mask itself
    labels = np.asarray(found, np.int64)
    outside = np.zeros(n, bool)
    outside[np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])] = True
    outside[0] = False
    return ~outside[labels]


def _kernel(size: int) -> np.ndarray:
    return np.ones((size, size), np.uint8)


def clean_mask(
    mask: np.ndarray,
    image: np.ndarray,
    *,
    erode_kernel: int = 3,
    dilate_kernel: int = 7,
    dilate_iterations: int = 1,
    telea_radius: float = 3.0,
    keep_border: int = 1,
) -> CleanedMask:
    """Clean a rendered hole mask for inpainting; see the module docstring.

    ``mask``: (H, W) bool, True = unobserved. ``image``: (H, W, 3) float32 in [0, 1].
    """
    mask = np.asarray(mask, bool)
    image = np.asarray(image, np.float32)
    if image.shape[:2] != mask.shape:
        raise ValueError(f"mask {mask.shape} and image {image.shape[:2]} differ in size")
    m8 = mask.astype(np.uint8)
    # 1. small holes: whatever a 3x3 erosion removes, and that is not next to a surviving hole
    eroded = cv2.erode(m8, _kernel(erode_kernel)) if erode_kernel > 1 else m8
    grown = cv2.dilate(eroded, _kernel(erode_kernel)) if erode_kernel > 1 else eroded
    small = mask & ~grown.astype(bool)
    out_image = image
    if small.any() and (~mask).any():
        img8 = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
        filled = cv2.inpaint(img8, small.astype(np.uint8), telea_radius, cv2.INPAINT_TELEA)
        out_image = image.copy()
        out_image[small] = filled[small].astype(np.float32) / 255.0
    # 2. dilate the remaining holes
    dilated = eroded
    if dilate_iterations > 0 and dilate_kernel > 1:
        dilated = cv2.dilate(eroded, _kernel(dilate_kernel), iterations=int(dilate_iterations))
    dilated = dilated.astype(bool)
    # 3. the border rows/columns keep their rendered values
    b = int(keep_border)
    if b > 0:
        border = np.zeros_like(mask)
        border[:b], border[-b:], border[:, :b], border[:, -b:] = True, True, True, True
        dilated = np.where(border, mask, dilated)
    # 4. fill enclosed islands of observed pixels inside the dilated mask
    dilated = fill_holes(dilated)
    return CleanedMask(inpaint_mask=dilated, small_holes=small & ~dilated, image=out_image)
