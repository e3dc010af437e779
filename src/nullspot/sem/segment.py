"""Foreground segmentation shared by the views: background flattening, mask, sub-pixel outline.

1. Otsu threshold (scikit-image) on a lightly smoothed image gives a first lever/chip mask.
2. The background is flattened: a quadratic surface fitted to the background pixels removes
   detector shading, then each row's background median is removed, which suppresses the
   horizontal charging streaks SEMs produce (they follow the scan lines).
3. The mask is re-thresholded, opened (removes streak remnants thinner than the opening), hole
   filled and reduced to its largest connected component.
4. The outline is the iso-contour (marching squares, :func:`skimage.measure.find_contours`) of the
   smoothed flattened image at the level half-way between background and object, restricted to a
   band around the mask boundary: sub-pixel points on every edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FeatureNotFoundError


@dataclass(frozen=True)
class Segmentation:
    flat: np.ndarray  #: background-flattened image
    smooth: np.ndarray  #: ``flat`` after Gaussian smoothing (contours are traced on this)
    mask: np.ndarray  #: object (lever + chip/tip) mask, largest component, holes filled
    background_level: float
    object_level: float
    noise: float  #: robust σ of the background pixels in ``flat``

    def outline(self, level: float | None = None, band_px: int = 4) -> np.ndarray:
        """Sub-pixel outline points (N × 2 array of x, y) of the mask boundary."""
        from skimage.measure import find_contours
        from scipy.ndimage import binary_dilation, binary_erosion
        from skimage.morphology import disk

        lev = 0.5 * (self.background_level + self.object_level) if level is None else level
        band = binary_dilation(self.mask, structure=disk(band_px)) & ~binary_erosion(self.mask, structure=disk(band_px))
        contours = find_contours(self.smooth, lev, mask=band)
        if not contours:
            raise FeatureNotFoundError("no object outline found in the image")
        pts = np.concatenate([c for c in contours if len(c) >= 5] or contours)
        return pts[:, ::-1].copy()  # (row, col) -> (x, y)


def _quadratic_design(x: np.ndarray, y: np.ndarray, nx: int, ny: int) -> np.ndarray:
    xs = x / nx - 0.5
    ys = y / ny - 0.5
    return np.stack([np.ones_like(xs), xs, ys, xs * xs, xs * ys, ys * ys], axis=1)


def segment(data: np.ndarray, smooth_px: float = 1.0, min_object_fraction: float = 0.002) -> Segmentation:
    """Segment the bright object (lever, chip, tip) from the darker background."""
    from scipy import ndimage as ndi
    from skimage.filters import gaussian, threshold_otsu
    from skimage.morphology import disk

    img = np.asarray(data, dtype=np.float64)
    ny, nx = img.shape
    sm0 = gaussian(img, 2.0)
    mask0 = sm0 > threshold_otsu(sm0)
    bg = ndi.binary_erosion(~mask0, structure=disk(3))
    if bg.sum() < 0.02 * img.size or mask0.sum() < min_object_fraction * img.size:
        raise FeatureNotFoundError(
            "cannot separate the lever from the background (no contrast between object and "
            "background found); check the image shows a bright lever on a darker background"
        )
    yy, xx = np.nonzero(bg)
    step = max(1, yy.size // 20000)
    A = _quadratic_design(xx[::step].astype(float), yy[::step].astype(float), nx, ny)
    coef, *_ = np.linalg.lstsq(A, img[yy[::step], xx[::step]], rcond=None)
    Y, X = np.mgrid[0:ny, 0:nx]
    surface = (_quadratic_design(X.ravel().astype(float), Y.ravel().astype(float), nx, ny) @ coef).reshape(ny, nx)
    flat = img - surface
    # Row-wise background median: removes charging streaks along the scan lines.
    counts = bg.sum(axis=1)
    masked = np.where(bg, flat, np.nan)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            row_med = np.nanmedian(masked, axis=1)
    row_med = np.where(counts >= 20, row_med, 0.0)
    row_med = np.nan_to_num(row_med)
    flat = flat - row_med[:, None]
    smooth = gaussian(flat, smooth_px) if smooth_px > 0 else flat
    bg_vals = flat[bg]
    bg_level = float(np.median(bg_vals))
    noise = float(1.4826 * np.median(np.abs(bg_vals - bg_level)))
    t = threshold_otsu(smooth)
    mask = smooth > t
    mask = ndi.binary_opening(mask, structure=disk(2))
    labels, n = ndi.label(mask)
    if n == 0:
        raise FeatureNotFoundError("no lever found in the image after thresholding")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    mask = labels == int(np.argmax(sizes))
    mask = ndi.binary_fill_holes(mask)
    obj_level = float(np.median(smooth[ndi.binary_erosion(mask, structure=disk(3))]))
    return Segmentation(flat, smooth, mask, bg_level, obj_level, noise)
