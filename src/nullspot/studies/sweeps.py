"""Contact-stiffness sweeps (Figs. 2B–C, S9, S10b): resonance and the four operating points per k1.

The first contact mode is the lowest root of the undamped determinant at every k1. Because
eigenfrequencies rise monotonically with added stiffness (Rayleigh), the lowest root at k1_i is the
continuation of the lowest root at k1_(i−1); the sweep checks that monotonicity and, on request,
tracks the second mode to detect crossing or veering. Where an operating point is born, leaves
through the free end or changes kind between neighbouring grid points, the sweep bisects in log k1
until the transition is located to 1 %, and where a branch jumps by more than ``jump_um`` between
neighbours it inserts points, so that a continuous branch is not mistaken for a jump (Suppl. Note 2);
a jump that survives bisection to 1 % is reported as a ``jump`` transition.
All evaluated points are part of the output grid.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ..contact import Contact
from ..errors import ParameterError
from ..nulls import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW, operating_points_batch
from ..parallel import run_tasks
from ..probe import Probe
from ..resonance import eigenfrequencies
from ..solver import BeamModel
from .provenance import labelled

POINTS = ("d_ns", "s_ns", "d_esbs", "s_esbs")
FIELDS = ("x_over_l", "from_end_um", "depth", "kind")
SCALARS = ("f_cr_hz", "f_undamped_hz", "q_factor", "rebound")


@dataclass(frozen=True)
class SweepSpec:
    """Everything a stiffness sweep needs except the k1 grid.

    ``contact`` is a template: its tip model, dashpots, slope and cone are used; k1 comes from the
    grid and k2 = ``k2_ratio``·k1.
    """

    probe: Probe
    contact: Contact
    model: str = "m3"
    k2_ratio: float = 0.0
    quasistatic_hz: float = QUASISTATIC_HZ
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW
    slope_window: tuple[float, float] = SLOPE_WINDOW
    overhang_width_ratio: float = 1.0
    second_mode: bool = False
    second_mode_max_hz: float = 2.2e6
    jump_um: float = 1.0
    refine: bool = True

    def beam(self, k1: np.ndarray) -> BeamModel:
        """The batched :class:`~nullspot.BeamModel` over ``k1`` (N/m) with k2 = ``k2_ratio`` · k1."""
        k1 = np.asarray(k1, float)
        return BeamModel(self.probe, self.contact, self.model, self.overhang_width_ratio,
                         normal_stiffness=k1, lateral_stiffness=self.k2_ratio * k1)

    def params(self) -> dict[str, Any]:
        """JSON-ready description (for resume signatures and provenance)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("probe", "contact")}
        d["probe"] = self.probe.to_lab_units()
        d["contact"] = {f: getattr(self.contact, f) for f in self.contact.__dataclass_fields__}
        return d


def evaluate(spec: SweepSpec, k1: np.ndarray) -> dict[str, list]:
    """Resonance and operating points at each k1 (one vectorised batch). JSON-ready lists."""
    k1 = np.atleast_1d(np.asarray(k1, float))
    ops = operating_points_batch(spec.beam(k1), spec.quasistatic_hz, spec.displacement_window,
                                 spec.slope_window)
    out: dict[str, list] = {"k1": k1.tolist()}
    out["f_cr_hz"] = [o.resonance.frequency for o in ops]
    out["f_undamped_hz"] = [o.resonance.undamped_frequency for o in ops]
    out["q_factor"] = [o.resonance.q_factor for o in ops]
    out["rebound"] = [o.rebound for o in ops]
    for p in POINTS:
        for f in FIELDS:
            out[f"{p}_{f}"] = [getattr(getattr(o, p), f) for o in ops]
    if spec.second_mode:
        out["f2_undamped_hz"] = eigenfrequencies(spec.beam(k1), 2)[:, 1].tolist()
    return out


def _task(args: tuple[SweepSpec, list[float]]) -> dict[str, list]:
    spec, k1 = args
    return evaluate(spec, np.array(k1))


def _merge(parts: list[dict[str, list]]) -> dict[str, np.ndarray]:
    keys = parts[0].keys()
    merged = {k: np.concatenate([np.asarray(p[k], dtype=object if k.endswith("_kind") else float) for p in parts])
              for k in keys}
    order = np.argsort(merged["k1"].astype(float))
    merged = {k: v[order] for k, v in merged.items()}
    _, first = np.unique(merged["k1"].astype(float), return_index=True)
    return {k: v[first] for k, v in merged.items()}


def _event(kind_a: str, kind_b: str) -> str:
    if kind_a != "interior" and kind_b == "interior":
        return "born"
    if kind_a == "interior" and kind_b != "interior":
        return "expelled"
    return "kind-change"


def _bisect(spec: SweepSpec, searches: list[tuple], extra: list[dict]) -> None:
    """Halve (geometrically) every bracket [point, k_low, k_high, …] wider than 1 % in k1 for which
    its search's ``still_open(b)``; ``update(b, result, j, k_mid)`` narrows it. ``searches`` are
    (brackets, still_open, update); each step evaluates the midpoints of every open bracket of every
    search in one batch (the brackets are independent, so each evolves as if bisected alone)."""
    for _ in range(40):
        open_ = [(b, update) for brackets, still_open, update in searches for b in brackets
                 if b[2] / b[1] > 1.01 and still_open(b)]
        if not open_:
            return
        mids = np.array([math.sqrt(b[1] * b[2]) for b, _ in open_])
        res = evaluate(spec, mids)
        extra.append(res)
        for j, (b, update) in enumerate(open_):
            update(b, res, j, mids[j])


def _transition_search(data: dict[str, np.ndarray]) -> tuple:
    """Brackets of every kind change between neighbours, how to narrow them, and their report."""
    k = data["k1"].astype(float)
    brackets = []
    for p in POINTS:
        kinds = data[f"{p}_kind"]
        for i in np.nonzero(kinds[1:] != kinds[:-1])[0]:
            brackets.append([p, k[i], k[i + 1], kinds[i], kinds[i + 1]])

    def update(b, res, j, mid):
        kind = res[f"{b[0]}_kind"][j]
        if kind == b[3]:
            b[1] = mid
        else:
            b[2] = mid
            b[4] = kind

    def report():
        return [{"point": b[0], "event": _event(b[3], b[4]), "k1": math.sqrt(b[1] * b[2]),
                 "from": b[3], "to": b[4], "k1_low": b[1], "k1_high": b[2]} for b in brackets]

    return brackets, lambda b: True, update, report


def _jump_search(spec: SweepSpec, data: dict[str, np.ndarray]) -> tuple:
    """Interior points that still move by more than ``jump_um`` between neighbours: each bracket
    keeps the half with the larger move; reported are those that still jump once bracketed within
    1 % in k1, as ``jump`` transitions with the positions on either side (µm from the free end)."""
    k = data["k1"].astype(float)
    brackets = []
    for p in POINTS:
        pos = data[f"{p}_from_end_um"].astype(float)
        inner = data[f"{p}_kind"] == "interior"
        for i in np.nonzero(inner[1:] & inner[:-1] & (np.abs(np.diff(pos)) > spec.jump_um))[0]:
            brackets.append([p, k[i], k[i + 1], pos[i], pos[i + 1]])

    def update(b, res, j, mid):
        if res[f"{b[0]}_kind"][j] != "interior":  # a kind change inside: located as such
            b[4] = b[3]
            return
        pm = float(res[f"{b[0]}_from_end_um"][j])
        if abs(pm - b[3]) >= abs(b[4] - pm):
            b[2], b[4] = mid, pm
        else:
            b[1], b[3] = mid, pm

    def report():
        return [{"point": b[0], "event": "jump", "k1": math.sqrt(b[1] * b[2]), "from": "interior", "to": "interior",
                 "k1_low": b[1], "k1_high": b[2], "from_end_um_low": b[3], "from_end_um_high": b[4]}
                for b in brackets if abs(b[4] - b[3]) > spec.jump_um]

    return brackets, lambda b: abs(b[4] - b[3]) > spec.jump_um, update, report


def _locate_transitions(spec: SweepSpec, data: dict[str, np.ndarray], extra: list[dict]) -> list[dict]:
    """Kind changes bisected until bracketed within 1 % in k1, then the jumps (:func:`_jump_search`);
    both searches share their evaluations."""
    searches = [_transition_search(data), _jump_search(spec, data)]
    _bisect(spec, [s[:3] for s in searches], extra)
    return [t for s in searches for t in s[3]()]


def _jump_refine(spec: SweepSpec, data: dict[str, np.ndarray], extra: list[dict], levels: int = 3) -> None:
    """Insert geometric midpoints where an interior branch moves more than ``jump_um`` per step."""
    for _ in range(levels):
        k = data["k1"].astype(float)
        mids = set()
        for p in ("d_ns", "d_esbs"):
            pos = data[f"{p}_from_end_um"].astype(float)
            inner = data[f"{p}_kind"] == "interior"
            both = inner[1:] & inner[:-1]
            jump = np.abs(np.diff(pos)) > spec.jump_um
            for i in np.nonzero(both & jump & (k[1:] / k[:-1] > 1.01))[0]:
                mids.add(math.sqrt(k[i] * k[i + 1]))
        if not mids:
            return
        res = evaluate(spec, np.array(sorted(mids)))
        extra.append(res)
        data.update(_merge([_as_lists(data), res]))


def _as_lists(data: dict[str, np.ndarray]) -> dict[str, list]:
    return {k: list(v) for k, v in data.items()}


def stiffness_sweep(
    spec: SweepSpec,
    k1: np.ndarray,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    store=None,
    chunk_size: int = 25,
) -> xr.Dataset:
    """Sweep k1 over ``k1`` (N/m, > 0) and return a Dataset on dim ``k1`` with ``transitions``.

    ``store`` (a :class:`nullspot.store.ChunkStore`) receives every finished chunk, and chunks it
    already holds are not recomputed (resume).
    """
    k1 = np.asarray(k1, float).ravel()
    if k1.size == 0:
        raise ParameterError("the stiffness grid is empty")
    if not np.all(np.isfinite(k1)) or np.any(k1 <= 0):
        raise ParameterError("stiffness grid values must be finite and > 0 N/m")
    k1 = np.unique(k1)
    chunks = [k1[i:i + chunk_size].tolist() for i in range(0, k1.size, chunk_size)]
    done = store.done() if store is not None else set()
    todo = [i for i in range(len(chunks)) if i not in done]
    parts: dict[int, dict] = {i: store.load(i) for i in done if i < len(chunks)} if store is not None else {}

    def keep(j: int, res: dict) -> None:
        i = todo[j]
        parts[i] = res
        if store is not None:
            store.save(i, res)

    run_tasks(_task, [(spec, chunks[i]) for i in todo], scheduler=scheduler, workers=workers,
              progress=progress, desc="k1 sweep", on_result=keep)
    data = _merge([parts[i] for i in range(len(chunks))])
    base = set(data["k1"].astype(float).tolist())
    extra: list[dict] = []
    transitions: list[dict] = []
    if spec.refine:
        _jump_refine(spec, data, extra)
        transitions = _locate_transitions(spec, data, extra)
        if extra:
            data = _merge([_as_lists(data), *extra])
    return _to_dataset(spec, data, transitions, base)


def _to_dataset(spec: SweepSpec, data: dict[str, np.ndarray], transitions: list[dict], base: set) -> xr.Dataset:
    k = data["k1"].astype(float)
    dv: dict[str, Any] = {}
    for name, v in data.items():
        if name != "k1":
            dv[name] = ("k1", np.asarray(v, dtype=str) if name.endswith("_kind") else v.astype(float))
    dv["k2"] = ("k1", spec.k2_ratio * k, {"units": "N/m"})
    dv["refined"] = ("k1", np.array([kk not in base for kk in k]), {"units": "1", "long_name": "added by refinement"})
    ds = xr.Dataset(dv, coords={"k1": ("k1", k, {"units": "N/m", "long_name": "normal contact stiffness"})})
    f1 = data["f_undamped_hz"].astype(float)
    labelled(ds, spec.probe, spec.contact, spec.model, None, k2_ratio=spec.k2_ratio,
             quasistatic_hz=spec.quasistatic_hz, transitions=json.dumps(transitions),
             first_mode_monotonic=int(bool(np.all(np.diff(f1) >= -1e-9 * f1[1:]))))
    if "f2_undamped_hz" in data:
        f2 = data["f2_undamped_hz"].astype(float)
        ratio = f2 / f1
        ds.attrs["min_mode_ratio_f2_over_f1"] = float(np.nanmin(ratio))
        ds.attrs["modes_cross_or_veer"] = int(bool(np.nanmin(ratio) < 1.1))
    return ds


def transitions_of(ds: xr.Dataset) -> list[dict]:
    """The transitions stored in a sweep Dataset."""
    return json.loads(ds.attrs.get("transitions", "[]"))


def sweep_json(ds: xr.Dataset) -> dict[str, Any]:
    """The ``nullspot sweep --json`` object (issue #3 contract)."""
    def clean(v):
        v = float(v)
        return v if math.isfinite(v) else None

    out: dict[str, Any] = {"k1": [float(v) for v in ds.k1.values],
                           "f_cr_hz": [clean(v) for v in ds.f_cr_hz.values]}
    for p in POINTS:
        out[p] = {f: ([str(v) for v in ds[f"{p}_{f}"].values] if f == "kind"
                      else [clean(v) for v in ds[f"{p}_{f}"].values]) for f in ("from_end_um", "x_over_l", "depth", "kind")}
    out["transitions"] = [{"point": t["point"], "event": t["event"], "k1": t["k1"]} for t in transitions_of(ds)]
    return out
