"""Four-model benchmark (Supplementary Note 2, Fig. S16, Table S3) and the m2 fold (Fig. S13).

Protocol: Multi75E-G geometry, vertical piezo drive, zero contact damping; k1 from 1e2 to 1e9 N/m;
k2/k1 ∈ {0, 0.4, 0.85, 1} for m1–m3 and {0, 0.25, 0.5, 0.85, 1} for m4 (k_cone = 2 kN/m).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..errors import ParameterError
from ..probe import Probe
from ..resonance import PIEZO_UNIT, resonances
from ..response import solve
from ..solver import BeamModel
from .provenance import labelled
from .sweeps import SweepSpec, evaluate

RATIOS = {"m1": (0.0, 0.4, 0.85, 1.0), "m2": (0.0, 0.4, 0.85, 1.0), "m3": (0.0, 0.4, 0.85, 1.0),
          "m4": (0.0, 0.25, 0.5, 0.85, 1.0)}
ALL_RATIOS = (0.0, 0.25, 0.4, 0.5, 0.85, 1.0)


def four_model_benchmark(probe: Probe, k1: np.ndarray | None = None, kcone: float = 2e3,
                         shape_k1: float = 1e6, fine_points: int = 46,
                         ratios: tuple[float, ...] | None = None) -> xr.Dataset:
    """Resonance, deepest near-tip displacement minimum and interior slope minimum per model/ratio/k1.

    ``ratios`` restricts the k2/k1 values (default: the protocol's, :data:`RATIOS` per model); the
    near-tip shapes and the fine m3 re-trace are at k2/k1 = 0.85, which is always included.
    """
    k1 = np.geomspace(1e2, 1e9, 57) if k1 is None else np.asarray(k1, float)
    if k1.size < 2 or np.any(k1 <= 0):
        raise ParameterError("the benchmark needs ≥ 2 positive k1 values")
    all_ratios = ALL_RATIOS if ratios is None else tuple(sorted(set(ratios) | {0.85}))
    models = ("m1", "m2", "m3", "m4")
    shape = (len(models), len(all_ratios), k1.size)
    keys = ("f_cr_hz", "d_ns_from_end_um", "d_ns_depth", "s_ns_x_over_l")
    data = {k: np.full(shape, np.nan) for k in keys}
    kinds = np.full(shape, "", dtype=object)
    for i, m in enumerate(models):
        tip = "cone-full" if m == "m4" else "rigid"
        for r in RATIOS[m]:
            if r not in all_ratios:
                continue
            j = all_ratios.index(r)
            spec = SweepSpec(probe, Contact(normal_stiffness=1.0, normal_damping=0.0, tip_model=tip,
                                            cone_lateral_stiffness=kcone), m, k2_ratio=r, refine=False)
            res = evaluate(spec, k1)
            for k in keys:
                data[k][i, j] = res[k]
            kinds[i, j] = res["d_ns_kind"]
    ds = xr.Dataset({k: (("model", "ratio", "k1"), v) for k, v in data.items()},
                    coords={"model": list(models), "ratio": list(all_ratios), "k1": ("k1", k1, {"units": "N/m"})})
    ds["d_ns_kind"] = (("model", "ratio", "k1"), kinds.astype(str))
    # near-tip mode shapes at k1 = shape_k1, k2 = 0.85 k1
    x = np.linspace(0.8, 1.0, 401) * probe.length
    shapes = []
    for m in models:
        c = Contact(normal_stiffness=shape_k1, lateral_ratio=0.85, normal_damping=0.0,
                    tip_model="cone-full" if m == "m4" else "rigid", cone_lateral_stiffness=kcone)
        f = resonances(BeamModel(probe, c, m))[0].frequency
        shapes.append(_relative_profile(probe, c, m, f, x))
    ds["near_tip_shape"] = (("model", "x"), np.array(shapes), {"long_name": f"|z|/max at f_CR, k1 = {shape_k1:g} N/m"})
    ds = ds.assign_coords(x=("x", x, {"units": "m"}))
    # fine re-trace of the m3 expulsion (Fig. S16c thin trace)
    coarse = ds.d_ns_kind.sel(model="m3", ratio=0.85).values
    idx = [i for i in range(1, k1.size) if coarse[i - 1] == "interior" and coarse[i] != "interior"]
    if idx:
        lo, hi = k1[max(idx[-1] - 3, 0)], k1[idx[-1]]
        kf = np.geomspace(lo, hi, fine_points)
        spec = SweepSpec(probe, Contact(normal_stiffness=1.0, normal_damping=0.0), "m3", k2_ratio=0.85, refine=False)
        res = evaluate(spec, kf)
        ds["m3_fine_d_ns_from_end_um"] = ("k1_fine", np.array(res["d_ns_from_end_um"]), {"units": "um"})
        ds["m3_fine_d_ns_kind"] = ("k1_fine", np.array(res["d_ns_kind"], dtype=str))
        ds = ds.assign_coords(k1_fine=("k1_fine", kf, {"units": "N/m"}))
    return labelled(ds, probe, None, ",".join(models), kcone=kcone, contact_from_end_um=probe.tip_setback * 1e6,
                    protocol="vertical piezo drive, zero contact damping")


def _relative_profile(probe: Probe, contact: Contact, model: str, frequency: float, x: np.ndarray) -> np.ndarray:
    """|z(x)| / max over the lever (Table S1 grid plus ``x``) under piezo drive at one frequency."""
    grid = np.unique(np.concatenate([np.linspace(0.0, probe.length, 601), x]))
    z = np.abs(solve(probe, contact, Drive.piezo(), [frequency], grid, model, orders=(0,)).z.values[0])
    return np.interp(x, grid, z) / z.max()


def _deep_minima(z: np.ndarray, depth_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Row, column of every interior local minimum of ``z`` (rows: batch) below ``depth_max``."""
    inner = (z[:, 1:-1] < z[:, :-2]) & (z[:, 1:-1] <= z[:, 2:]) & (z[:, 1:-1] < depth_max)
    rows, cols = np.nonzero(inner)
    return rows, cols + 1


def near_tip_nodes(probe: Probe, contact: Contact, model: str, frequency: float,
                   window: tuple[float, float] = (0.8, 1.0), depth_max: float = 0.05, n: int = 2001) -> list[dict]:
    """All deep local minima of the on-resonance |z| near the tip (spurious nodes show up here)."""
    x = np.linspace(window[0], window[1], n) * probe.length
    z = _relative_profile(probe, contact, model, frequency, x)[None, :]
    _, cols = _deep_minima(z, depth_max)
    return [{"from_end_um": float((probe.length - x[k]) * 1e6), "depth": float(z[0, k])} for k in cols]


def fold_study(probe: Probe, k1: np.ndarray | None = None, kcone: float = 2e3, tip_height: float = 15e-6,
               window: tuple[float, float] = (0.8, 1.0), depth_max: float = 0.05, n: int = 2001) -> xr.Dataset:
    """Fig. S13: D-NS vs k1 for (cubic m2, two-segment m3) × (rigid, elastic cone), tall tip, k2 = 0.85 k1.

    Besides the deepest minimum, every further deep near-tip node (|z|/max < ``depth_max`` on ``n``
    points over ``window``) is recorded: the spurious second node of the cubic extrapolation. Each
    combination is one batch over k1 (resonances and on-resonance profiles).
    """
    k1 = np.geomspace(1e2, 1e8, 91) if k1 is None else np.asarray(k1, float)
    tall = probe.replace(tip_height=tip_height)
    combos = [("m2", "rigid"), ("m2", "cone-full"), ("m3", "rigid"), ("m3", "cone-full")]
    main = np.full((4, k1.size), np.nan)
    second = np.full((4, k1.size), np.nan)
    xw = np.linspace(window[0], window[1], n)
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, 601), xw]))
    at_window = np.searchsorted(grid, xw)
    for i, (m, tip) in enumerate(combos):
        c = Contact(normal_stiffness=1.0, normal_damping=0.0, tip_model=tip, cone_lateral_stiffness=kcone)
        bm = BeamModel(tall, c, m, normal_stiffness=k1, lateral_stiffness=0.85 * k1)
        f = np.array([r.frequency for r in resonances(bm)])
        z = np.abs(bm.fields(2 * np.pi * f[:, None], grid, PIEZO_UNIT[None], orders=(0,))[0]).reshape(k1.size, -1)
        zw = z[:, at_window] / z.max(axis=1, keepdims=True)
        rows, cols = _deep_minima(zw, depth_max)
        for r in range(k1.size):
            sel = cols[rows == r]
            order = sel[np.argsort(zw[r, sel], kind="stable")]
            if order.size:
                main[i, r] = (1 - xw[order[0]]) * tall.length * 1e6
            if order.size > 1:
                second[i, r] = (1 - xw[order[1]]) * tall.length * 1e6
    labels = [f"{m}/{'rigid' if t == 'rigid' else 'cone'}" for m, t in combos]
    ds = xr.Dataset(
        {"d_ns_from_end_um": (("combination", "k1"), main, {"units": "um"}),
         "secondary_node_from_end_um": (("combination", "k1"), second, {"units": "um"})},
        coords={"combination": labels, "k1": ("k1", k1, {"units": "N/m"})},
    )
    return labelled(ds, tall, None, "m2,m3", tip_height_um=tip_height * 1e6, kcone=kcone, k2_ratio=0.85,
                    contact_from_end_um=probe.tip_setback * 1e6)
