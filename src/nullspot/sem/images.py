"""SEM images: loading a TIFF and finding its pixel size (µm/px) in the tags SEMs write.

Pixel size sources, in order: a value given by the user; the Zeiss ``CZ_SEM`` tag
(``AP_IMAGE_PIXEL_SIZE``, e.g. ZEISS Merlin as in the paper); the FEI/Thermo ``FEI_HELIOS``/``FEI_SFEG``
tag (``[Scan] PixelWidth`` in metres); ImageJ metadata (``unit=micron`` + XResolution); TIFF
XResolution with a metric ResolutionUnit. Inch-based resolution tags are ignored: image programs
write 72 or 96 dpi there, which says nothing about the sample.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScaleError, SEMError, SEMWarning

_UNIT_TO_UM = {
    "pm": 1e-6, "nm": 1e-3, "um": 1.0, "µm": 1.0, "μm": 1.0, "micron": 1.0, "microns": 1.0,
    "micrometer": 1.0, "micrometre": 1.0, "mm": 1e3, "cm": 1e4, "m": 1e6,
}


@dataclass(frozen=True)
class SEMImage:
    """A grayscale SEM image as floats in [0, 1] with its pixel size.

    ``data[row, col]``; ``scale_um_per_px`` is the (square) pixel size, ``scale_source`` says where
    it came from (``"user"``, ``"CZ_SEM"``, ``"FEI"``, ``"ImageJ"``, ``"TIFF resolution"``) or is
    ``None`` when no scale is known (measurements then raise :class:`ScaleError`).
    """

    data: np.ndarray
    scale_um_per_px: float | None
    scale_source: str | None = None
    path: str | None = None
    metadata: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the image in pixels."""
        return self.data.shape  # type: ignore[return-value]

    def require_scale(self) -> float:
        """The pixel size in µm/px, or a :class:`ScaleError` naming the fix."""
        if self.scale_um_per_px is None:
            where = f" of {self.path}" if self.path else ""
            raise ScaleError(
                f"no pixel size in the TIFF metadata{where} and none given; pass the scale "
                "(--scale-um-per-px, or scale_um_per_px=...) read from the SEM scale bar"
            )
        return self.scale_um_per_px


def _to_gray(arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == 3 and arr.shape[-1] in (3, 4):
        from skimage.color import rgb2gray

        arr = rgb2gray(arr[..., :3])
    elif arr.ndim == 3 and arr.shape[0] in (3, 4):
        from skimage.color import rgb2gray

        arr = rgb2gray(np.moveaxis(arr[:3], 0, -1))
    elif arr.ndim == 3:
        arr = arr[0]
    if arr.ndim != 2:
        raise SEMError(f"expected a 2-D grayscale image, got an array of shape {arr.shape}")
    data = arr.astype(np.float64)
    if not np.all(np.isfinite(data)):
        raise SEMError("the image contains NaN or infinite pixel values")
    lo, hi = float(data.min()), float(data.max())
    if hi - lo <= 0:
        raise SEMError("the image is blank (all pixels have the same value)")
    return (data - lo) / (hi - lo)


def check_scale(value: float, name: str = "scale_um_per_px") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ScaleError(f"{name} must be a number in µm/px, got {value!r}") from None
    if not math.isfinite(v) or not (1e-6 <= v <= 1e3):
        raise ScaleError(f"{name} = {value!r} µm/px is outside the valid range [1e-06, 1000] µm/px")
    return v


def _unit_um(unit: Any) -> float | None:
    if not isinstance(unit, str):
        return None
    return _UNIT_TO_UM.get(unit.strip().replace("\\u00B5", "µ").lower())


def scale_from_tiff(tif: Any) -> tuple[float | None, str | None, dict[str, Any]]:
    """(µm/px, source, metadata) from an open :class:`tifffile.TiffFile`."""
    meta: dict[str, Any] = {}
    sem = getattr(tif, "sem_metadata", None)
    if sem:
        meta["CZ_SEM"] = {k: v for k, v in sem.items() if k}
        for key in ("ap_image_pixel_size", "ap_pixel_size"):
            entry = sem.get(key)
            if isinstance(entry, tuple) and len(entry) >= 3 and isinstance(entry[1], (int, float)):
                factor = _unit_um(entry[2])
                if factor is not None and entry[1] > 0:
                    return float(entry[1]) * factor, "CZ_SEM", meta
    fei = getattr(tif, "fei_metadata", None)
    if fei:
        meta["FEI"] = fei
        for section in ("Scan", "EScan", "IScan"):
            px = fei.get(section, {}).get("PixelWidth") if isinstance(fei.get(section), dict) else None
            if isinstance(px, (int, float)) and px > 0:
                return float(px) * 1e6, "FEI", meta
    page = tif.pages.first
    ij = getattr(tif, "imagej_metadata", None)
    xres = page.tags.get("XResolution")
    if ij and xres is not None:
        meta["ImageJ"] = ij
        factor = _unit_um(ij.get("unit"))
        num, den = xres.value
        if factor is not None and num > 0:
            return factor * den / num, "ImageJ", meta
    resunit = page.tags.get("ResolutionUnit")
    if xres is not None and resunit is not None:
        unit = int(resunit.value)
        per = {3: 1e4, 4: 1e3, 5: 1.0}.get(unit)  # centimetre, millimetre, micrometre
        num, den = xres.value
        if per is not None and num > 0:
            return per * den / num, "TIFF resolution", meta
    return None, None, meta


def load_image(path: str | Path, scale_um_per_px: float | None = None) -> SEMImage:
    """Read a TIFF (or any image scikit-image reads) and its pixel size.

    A ``scale_um_per_px`` given here wins over the metadata; if both exist and differ by more
    than 2 % an :class:`SEMWarning` says so.
    """
    import tifffile

    p = Path(path)
    if not p.is_file():
        raise SEMError(f"SEM image {p} does not exist")
    meta: dict[str, Any] = {}
    tag_scale = source = None
    try:
        with tifffile.TiffFile(p) as tif:
            arr = tif.pages.first.asarray()
            tag_scale, source, meta = scale_from_tiff(tif)
    except tifffile.TiffFileError:
        try:
            from skimage.io import imread

            arr = imread(p)
        except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file for the user
            raise SEMError(f"cannot read image {p}: {exc}") from None
    data = _to_gray(arr)
    if scale_um_per_px is not None:
        user = check_scale(scale_um_per_px)
        if tag_scale is not None and abs(user / tag_scale - 1.0) > 0.02:
            warnings.warn(
                f"{p.name}: the given scale {user:.5g} µm/px differs from the {source} metadata "
                f"({tag_scale:.5g} µm/px); using the given scale",
                SEMWarning,
                stacklevel=2,
            )
        return SEMImage(data, user, "user", str(p), meta)
    return SEMImage(data, tag_scale, source, str(p), meta)


def from_array(data: np.ndarray, scale_um_per_px: float | None = None) -> SEMImage:
    """An :class:`SEMImage` from an array already in memory."""
    scale = None if scale_um_per_px is None else check_scale(scale_um_per_px)
    return SEMImage(_to_gray(data), scale, None if scale is None else "user")


def write_tiff(path: str | Path, data: np.ndarray, scale_um_per_px: float | None, flavor: str = "zeiss") -> Path:
    """Write an 8/16-bit image with its pixel size the way an SEM would.

    ``flavor``: ``"zeiss"`` (CZ_SEM tag), ``"fei"`` (FEI_HELIOS tag), ``"resolution"`` (metric
    XResolution/YResolution tags) or ``"none"`` (no scale at all).
    """
    import tifffile

    p = Path(path)
    arr = np.asarray(data)
    kwargs: dict[str, Any] = {}
    extratags: list[tuple] = []
    if scale_um_per_px is not None and flavor != "none":
        s = float(scale_um_per_px)
        if flavor == "zeiss":
            text = (
                "0\r\n0\r\nAP_IMAGE_PIXEL_SIZE\r\nImage Pixel Size = "
                f"{s * 1e3:.6g} nm\r\nDP_DETECTOR_CHANNEL\r\nSignal A = SE2\r\n"
            )
            extratags.append((34118, "s", 0, text, True))
        elif flavor == "fei":
            text = f"[User]\r\nUser=nullspot\r\n[Scan]\r\nPixelWidth={s * 1e-6:.6e}\r\nPixelHeight={s * 1e-6:.6e}\r\n"
            extratags.append((34682, "s", 0, text, True))
        elif flavor == "resolution":
            kwargs["resolution"] = (1e4 / s, 1e4 / s)
            kwargs["resolutionunit"] = "CENTIMETER"
        else:
            raise SEMError(f"unknown TIFF flavor {flavor!r}; use zeiss, fei, resolution or none")
    tifffile.imwrite(p, arr, extratags=extratags, **kwargs)
    return p
