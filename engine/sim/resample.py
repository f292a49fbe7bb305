"""Fixed-point resampling maps: the geometry is fixed, so maps are converted once."""

import cv2
import numpy as np


def fixed_maps(tex_cr: np.ndarray):
    """OpenCV fixed-point maps (faster to apply) from float coordinates (..., 2) (col, row)."""
    mx = np.ascontiguousarray(tex_cr[..., 0], np.float32)
    my = np.ascontiguousarray(tex_cr[..., 1], np.float32)
    return cv2.convertMaps(mx, my, cv2.CV_16SC2)


def remap(image: np.ndarray, map1: np.ndarray, map2: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` at precomputed maps; zero outside."""
    return cv2.remap(image, map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
