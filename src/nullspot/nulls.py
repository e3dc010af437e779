"""Operating points of Table 1: D-NS, S-NS (on resonance) and D-ESBS, S-ESBS (quasistatic).

Each is the minimum of |z| (displacement) or |z′| (slope) inside a search window, found by the one
null search :func:`nullspot.minima.find_minima` on a grid and, for the beam, refined by a
safeguarded Newton iteration on d|F|²/dx = 2 Re(F̄ F′) using the closed-form derivatives, so it
does not sit on a grid point. A minimum is ``interior`` when it is a local minimum strictly inside
the window (and, for the slope, not the kink of |z′| at x_c, where z″ jumps); ``boundary`` when
the smallest value in the window sits on its edge (e.g. a null pushed out through the free end);
``exterior`` when, on request, such a null is extrapolated beyond the free end; ``none`` when the
drive produces no response in the window. Depth = |F|min / max|F| over the whole lever at that
frequency.

:class:`OperatingPoints` and :class:`NullPoint` are model-independent: any model that samples z
and z′ along the lever (e.g. the 3-D finite-element model) builds them with :func:`find_null`,
:func:`rebound` and :class:`OperatingPoints` directly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .contact import Contact
from .defaults import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW
from .drive import CHANNELS, unit_amplitudes
from .errors import ParameterError
from .minima import find_minima
from .probe import Probe
from .resonance import PIEZO_UNIT, Resonance, resonances
from .solver import GRID_POSITIONS, BeamModel

#: Grid points over the lever (Table S1, Npts = 600).
GRID_POINTS = 600

ES_UNIT = unit_amplitudes("electrostatic")
ES_CHANNEL = CHANNELS.index("electrostatic")


@dataclass(frozen=True)
class NullPoint:
    """One operating point: position, depth and kind (numbers are NaN when kind is ``none``).

    ``x_over_l`` x/L from the clamp (> 1 for an ``exterior`` point beyond the free end),
    ``from_end_um`` (L − x) in µm, ``depth`` |F|min / max|F| over the lever, ``kind`` one of
    :data:`nullspot.minima.KINDS`.
    """

    x_over_l: float
    from_end_um: float
    depth: float
    kind: str  # "interior" | "boundary" | "exterior" | "none"

    @classmethod
    def at(cls, x_over_l: float, depth: float, kind: str, length: float) -> "NullPoint":
        """The point at x/L on a lever of ``length`` (m); all numbers NaN when ``kind`` is ``none``."""
        if str(kind) == "none":
            return cls(math.nan, math.nan, math.nan, "none")
        x = float(x_over_l)
        return cls(x, float((1.0 - x) * (length * 1e6)), float(depth), str(kind))

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN → None)."""
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


def separation_um(d_ns_from_end_um, d_ns_kind, d_esbs_from_end_um, d_esbs_kind):
    """D-NS − D-ESBS in µm from the free end, elementwise; NaN unless both are ``interior``.

    Positive when the D-ESBS lies nearer the free end. Arguments broadcast (numbers, arrays or
    xarray objects of positions and kinds); the result is a float for scalar input.
    """
    both = (np.asarray(d_ns_kind) == "interior") & (np.asarray(d_esbs_kind) == "interior")
    with np.errstate(invalid="ignore"):
        sep = np.where(both, np.asarray(d_ns_from_end_um, float) - np.asarray(d_esbs_from_end_um, float), np.nan)
    return float(sep) if sep.ndim == 0 else sep


def rebound(z_on_resonance: np.ndarray) -> np.ndarray | float:
    """Rebound |z(L)| / max|z| of on-resonance displacement samples (last sample = free end).

    ``z_on_resonance`` (…, n) complex or real along the lever; NaN where the response is zero.
    """
    a = np.abs(np.asarray(z_on_resonance))
    peak = a.max(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(peak > 0, a[..., -1] / np.where(peak > 0, peak, 1.0), np.nan)
    return float(r) if r.ndim == 0 else r


@dataclass(frozen=True)
class OperatingPoints:
    """Resonance, rebound and the four operating points of one contact, for any model.

    ``model`` names the model (``m1``–``m4`` for the beam, e.g. ``fem3d``), ``tip_model`` the tip
    treatment; ``info`` holds model-specific facts (mesh size, timings, …) that :meth:`to_dict`
    appends to the JSON object.
    """

    model: str
    tip_model: str
    resonance: Resonance
    contact_x_over_l: float
    rebound: float
    d_ns: NullPoint
    s_ns: NullPoint
    d_esbs: NullPoint
    s_esbs: NullPoint
    quasistatic_hz: float
    info: dict = field(default_factory=dict)

    @property
    def separation_um(self) -> float:
        """D-NS − D-ESBS in µm from the free end (> 0: D-ESBS nearer the end); NaN unless both interior."""
        return separation_um(self.d_ns.from_end_um, self.d_ns.kind, self.d_esbs.from_end_um, self.d_esbs.kind)

    def to_dict(self) -> dict:
        """The JSON object of the ``operating-points`` CLI contract (NaN → None), then ``info``."""
        sep = self.separation_um
        d = {
            "model": self.model,
            "tip_model": self.tip_model,
            "f_cr_hz": self.resonance.frequency if math.isfinite(self.resonance.frequency) else None,
            "f_undamped_hz": self.resonance.undamped_frequency,
            "q_factor": self.resonance.q_factor if math.isfinite(self.resonance.q_factor) else None,
            "contact_x_over_l": self.contact_x_over_l,
            "rebound": self.rebound,
            "quasistatic_hz": self.quasistatic_hz,
            "d_ns": self.d_ns.to_dict(),
            "s_ns": self.s_ns.to_dict(),
            "d_esbs": self.d_esbs.to_dict(),
            "s_esbs": self.s_esbs.to_dict(),
            "separation_um": sep if math.isfinite(sep) else None,
        }
        if self.resonance.note:
            d["f_cr_note"] = self.resonance.note + "; D-NS and S-NS at the natural frequency |ω*|/2π"
        d.update(self.info)
        return d


def find_null(x_over_l: np.ndarray, values: np.ndarray, window: tuple[float, float], length: float,
              evaluate=None, *, kink: float | None = None, extrapolate: float = 0.0) -> NullPoint:
    """The minimum of |values| inside ``window`` (x/L) of one sampled curve, as a :class:`NullPoint`.

    ``x_over_l`` (n,) increasing positions, ``values`` (n,) complex or real samples of z or z′,
    ``length`` the lever length L (m). ``evaluate(x_over_l_array)`` (optional) evaluates the
    model's field exactly at positions x/L: returning F (m,) refines by golden section on |F|,
    returning F, dF/d(x/L), d²F/d(x/L)² stacked (3, m) by Newton. ``kink``/``extrapolate`` as in
    :func:`nullspot.minima.find_minima` (``extrapolate`` in units of L).
    """
    fld = None
    if evaluate is not None:
        def fld(rows):
            return lambda xx: np.atleast_2d(evaluate(xx))
    m = find_minima(x_over_l, values, window, field=fld, kink=kink, extrapolate=extrapolate)
    return NullPoint.at(m.x, m.depth, m.kind, length)


def _check_window(name: str, w: tuple[float, float]) -> tuple[float, float]:
    """Validate a search window (start, end) in x/L: 0 ≤ start < end ≤ 1."""
    a, b = float(w[0]), float(w[1])
    if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a < b <= 1.0):
        raise ParameterError(f"{name} must satisfy 0 ≤ start < end ≤ 1 (in x/L), got ({a:g}, {b:g})")
    return a, b


@functools.lru_cache(maxsize=64)
def _grid(grid_points: int, xc: float, dwin: tuple, swin: tuple) -> np.ndarray:
    """The search grid (x/L): ``grid_points`` intervals plus x_c and the window edges (read-only, memoised)."""
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, grid_points + 1), [xc], dwin, swin]))
    grid.setflags(write=False)
    return grid


#: The four operating points of Table 1: (key, drive, derivative order, searched in the slope window).
_POINTS = (("d_ns", "piezo", 0, False), ("s_ns", "piezo", 1, True),
           ("d_esbs", "electrostatic", 0, False), ("s_esbs", "electrostatic", 1, True))


def _beam_field(bm: BeamModel, solution, omega: np.ndarray, amps: np.ndarray, order: np.ndarray,
                group: np.ndarray, grid: np.ndarray | None = None, grid_fields: np.ndarray | None = None):
    """:data:`~nullspot.minima.FieldFactory` of the beam: F = z^(order) and two x/L-derivatives, exact.

    One search row per (batch entry, field): row r is the field of ``group[r]`` (0: piezo at f_CR,
    1: electrostatic at the quasistatic frequency), i.e. the solution at ``omega[r]`` for drive
    ``amps[r]``, and samples derivative ``order[r]``; rows are ``entry + nb·field``. For one contact
    (``grid_fields`` given) the exact z..z‴ of each group on the ``grid`` (``grid_fields`` (4, group, n), SI) are carried
    to the positions asked for from the nearest grid sample on the same segment
    (:meth:`BeamModel.local_fields`); for a batch each group is solved once per entry (one
    position each), so the piezo rows never pay for the electrostatic load's particular solution.
    """
    nb = bm.batch_size
    L = bm.probe.length
    scale = np.array([1.0, L, L * L])[:, None]

    def for_rows(rows):
        rows = np.asarray(rows)
        k = np.arange(3)[:, None]
        if grid_fields is not None:  # one contact
            g, j = group[rows], order[rows][None, :] + k
            om, load = omega[rows], amps[rows, ES_CHANNEL]
            xc = bm.layout.contact * (1 + 1e-15)
            n1 = int(np.searchsorted(grid, xc, side="right"))  # segment-1 samples
            cols = np.arange(rows.size)[None, :]
            last = grid.size - 1

            def evaluate(x):
                i = np.searchsorted(grid, x)
                i.clip(1, last, out=i)
                i -= x - grid[i - 1] <= grid[i] - x  # nearest sample
                i = np.where(x <= xc, np.minimum(i, n1 - 1), np.maximum(i, n1))  # on the same segment
                state = grid_fields[:, g, i]  # (4, m)
                return bm.local_fields(om, load, grid[i], state, x)[j, cols] * scale

            return evaluate
        parts = []
        for gg in np.unique(group[rows]):
            sel = np.nonzero(group[rows] == gg)[0]
            r = rows[sel]
            sol = bm.subset(r % nb).pointwise(omega[r], amps[r], (r.size,))
            parts.append((sel, sol, order[r][None, :] + k, np.arange(r.size)[None, :]))

        def evaluate(x):
            out = np.empty((3, rows.size), complex)
            for sel, sol, idx, cols in parts:
                out[:, sel] = sol.eval(x[sel])[idx, cols] * scale
            return out

        return evaluate

    return for_rows


#: The piezo and electrostatic unit drives, the amplitudes of the grid's one solve.
_BOTH = np.stack([PIEZO_UNIT, ES_UNIT])
_BOTH.setflags(write=False)
#: Where the four searches' samples sit in the grid's fields (order, frequency, drive): (resonance,
#: piezo) for D-NS, S-NS and (quasistatic, electrostatic) for D-ESBS, S-ESBS, in the order of _POINTS.
_ORDERS = np.array([j for _, _, j, _ in _POINTS])
_GROUPS = np.array([0 if drive == "piezo" else 1 for _, drive, _, _ in _POINTS])


@functools.lru_cache(maxsize=64)
def _search_rows(nb: int, xc: float, dwin: tuple, swin: tuple):
    """Per-row constants of the four searches of ``nb`` entries as one (rows entry + nb·point, in the
    order of :data:`_POINTS`): derivative order, group, drive amplitudes, window and kink (read-only, memoised)."""
    slope = np.array([s for *_, s in _POINTS])
    group = np.repeat(_GROUPS, nb)
    out = (np.repeat(_ORDERS, nb), group, _BOTH[group],
           np.repeat(np.where(slope, swin[0], dwin[0]), nb), np.repeat(np.where(slope, swin[1], dwin[1]), nb),
           np.repeat(np.where(slope, xc, np.nan), nb))
    for a in out:
        a.setflags(write=False)
    return out


def operating_points_batch(
    bm: BeamModel,
    quasistatic_hz: float = QUASISTATIC_HZ,
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW,
    slope_window: tuple[float, float] = SLOPE_WINDOW,
    grid_points: int = GRID_POINTS,
) -> list[OperatingPoints]:
    """Resonance and the four operating points of Table 1 for every batch entry of ``bm``.

    D-NS = min |z| in ``displacement_window`` and S-NS = min |z′| in ``slope_window`` at f_CR
    (at |ω*|/2π for an overdamped mode, which has no peak) under the piezo drive; D-ESBS and S-ESBS the same under the body-electrostatic load at
    ``quasistatic_hz``. Fields are sampled on ``grid_points`` intervals (plus x_c and the window
    edges) and every minimum is refined with the closed-form derivatives (:func:`find_minima`):
    the four searches of all entries run as one vectorised search, refined together.
    """
    dwin = _check_window("displacement_window", displacement_window)
    swin = _check_window("slope_window", slope_window)
    qs = float(quasistatic_hz)
    if not (math.isfinite(qs) and qs > 0):
        raise ParameterError(f"quasistatic_hz must be a positive frequency, got {quasistatic_hz!r}")
    if qs >= 0.5 * bm.max_frequency():  # (well below the solver's range it cannot fail)
        bm.check_frequencies(2 * np.pi * np.array([qs]))
    res = resonances(bm)
    nb = len(res)
    fcr = np.array([r.natural_frequency for r in res])  # |ω*|/2π where Q < 1/√2 (no peak)
    xc = bm.layout.contact
    grid = _grid(grid_points, xc, dwin, swin)
    om_r = 2 * np.pi * fcr
    om_q = 2 * np.pi * qs
    order, group, amps, lo, hi, kink = _search_rows(nb, xc, dwin, swin)
    # fields on the grid in one call: (resonance, quasistatic) × (piezo, electrostatic), orders 0, 1;
    # the resonance is piezo-driven and the quasistatic point electrostatic
    solution = grid_fields = None
    if not bm._one_contact:  # a batch (even of one)
        omega = np.stack([om_r, np.full(nb, om_q)], axis=-1)  # (nb, 2)
        solution = bm.solution(omega if nb > 1 else omega[0], _BOTH)
        f = solution.fields(grid, (0, 1))
        f = {j: f[j].reshape(nb, 2, 2, -1) for j in (0, 1)}
        vals = np.concatenate([f[j][:, g, g] for j, g in zip(_ORDERS, _GROUPS)])
        om = np.concatenate([om_r, om_r, np.full(2 * nb, om_q)])
        z_res = f[0][:, 0, 0]
    else:  # z..z‴ on the grid: the refinement carries them to its positions (_beam_field)
        omega = np.array([om_r[0], om_q])
        if grid.size <= GRID_POSITIONS:
            f = bm.grid_fields(omega, grid, _BOTH, (0, 1, 2, 3), stacked=True)  # (order, frequency, drive, n)
        else:  # a finer grid: the map path
            f = bm.fields(omega, grid, _BOTH, (0, 1, 2, 3))
            f = np.stack([f[j] for j in range(4)])
        grid_fields = f[:, (0, 1), (0, 1)]  # (order, group, n): piezo at f_CR, electrostatic at the quasistatic frequency
        vals = grid_fields[_ORDERS, _GROUPS]
        om = np.array([om_r[0], om_r[0], om_q, om_q])
        z_res = vals[0]
    m = find_minima(grid, vals, (lo, hi), kink=kink,
                    field=_beam_field(bm, solution, om, amps, order, group, grid, grid_fields))
    reb = np.atleast_1d(rebound(z_res)).tolist()
    L = bm.probe.length
    mx, md, mk = m.x.tolist(), m.depth.tolist(), m.kind.tolist()
    return [
        OperatingPoints(model=bm.model, tip_model=bm.tip_model, resonance=res[i], contact_x_over_l=xc,
                        rebound=reb[i], quasistatic_hz=qs,
                        **{key: NullPoint.at(mx[i + p * nb], md[i + p * nb], mk[i + p * nb], L)
                           for p, (key, *_) in enumerate(_POINTS)})
        for i in range(nb)
    ]


def operating_points(
    probe: Probe,
    contact: Contact,
    model: str = "m3",
    *,
    quasistatic_hz: float = QUASISTATIC_HZ,
    overhang_width_ratio: float = 1.0,
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW,
    slope_window: tuple[float, float] = SLOPE_WINDOW,
) -> OperatingPoints:
    """f_CR, Q, rebound and D-NS, S-NS, D-ESBS, S-ESBS of one probe and contact (Table 1)."""
    bm = BeamModel(probe, contact, model, overhang_width_ratio)
    return operating_points_batch(bm, quasistatic_hz, displacement_window, slope_window)[0]
