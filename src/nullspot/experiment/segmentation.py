"""Segmentation of PPLN domains from PFM phase images.

Each image's dominant phase axis (:mod:`.phase_axis`), the sign of cos(phase − axis), a 3×3
median filter; the labels of all images are aligned to one reference (so "domain A" is the same
domain at every position) and by default combined into one consensus mask (majority vote) used
for every image; images whose phase does not separate two populations do not vote. Pixels within
a margin of a wall can be excluded with :func:`wall_band`.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import ndimage

from .errors import AnalysisError, DataWarning
from .phase_axis import dominant_phase_axis

__all__ = ["consensus_masks", "domain_labels", "segment_domains", "wall_band"]


def segment_domains(phase_deg: np.ndarray, *, smooth_px: int = 3, min_fraction: float = 0.1):
    """Two-domain label image (bool) from a phase image, or None when the phase shows one domain."""
    ph = np.deg2rad(np.asarray(phase_deg, float))
    if ph.ndim != 2:
        raise AnalysisError("phase image must be 2-D")
    lab = np.cos(ph - dominant_phase_axis(np.exp(1j * ph))) > 0
    if smooth_px and smooth_px > 1:
        lab = ndimage.median_filter(lab.astype(np.uint8), size=smooth_px, mode="nearest") > 0
    frac = float(np.mean(lab))
    if min(frac, 1 - frac) < min_fraction:
        return None
    return lab


def wall_band(mask: np.ndarray, px: int) -> np.ndarray:
    """Pixels within ``px`` of a domain wall, on both sides alike (``px`` = 0: none)."""
    mask = np.asarray(mask, bool)
    edge = np.zeros_like(mask)
    dx = mask[:, 1:] != mask[:, :-1]
    dy = mask[1:, :] != mask[:-1, :]
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    if px <= 0:
        return np.zeros_like(mask)
    return ndimage.binary_dilation(edge, iterations=px - 1) if px > 1 else edge


def domain_labels(phases: dict) -> dict:
    """:func:`segment_domains` of every phase image ``{key: phase_deg}`` → ``{key: labels or None}``:
    the one segmentation of an image, shared by the screening and :func:`consensus_masks`."""
    return {key: segment_domains(ph) for key, ph in phases.items()}


def consensus_masks(labels: dict, *, per_image: bool = False) -> dict:
    """Domain masks ``{key: bool image}`` from the :func:`domain_labels` of the images of one area.

    Labels are aligned to the most balanced one; every key gets the majority vote of the images
    that separate two domains, or (``per_image``) its own labels where it has them. No image
    with two domains → :class:`AnalysisError`; some without → a :class:`DataWarning`.
    """
    labs = dict(labels)
    good = [key for key, v in labs.items() if v is not None]
    if not good:
        raise AnalysisError("the phase images do not separate two domains at any position; "
                            "give a mask")
    ref = labs[min(good, key=lambda key: abs(np.mean(labs[key]) - 0.5))]
    for key in good:
        if np.mean(labs[key] == ref) < 0.5:
            labs[key] = ~labs[key]
    consensus = np.mean([labs[key] for key in good], axis=0) > 0.5
    bad = [key for key in labs if labs[key] is None]
    if bad:
        warnings.warn(f"{len(bad)} image(s) without two phase domains: used the consensus mask",
                      DataWarning, stacklevel=4)
    if not per_image:
        return {key: consensus for key in labs}
    return {key: (consensus if v is None else v) for key, v in labs.items()}
