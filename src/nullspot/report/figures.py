"""The one figure the analyses do not draw already: each tune with its DHO fit, for the
report's position selector (matplotlib, Agg).

All positions of a load share one set of axes (log amplitude, phase, the sweep's frequency
window), so that a person stepping through positions sees the resonance shrink towards the D-NS
on the same scale. The axes are drawn once per load; per position only the curves are drawn onto
a copy of that background (blitting), which keeps a 30-position load to a fraction of a second.
"""

from __future__ import annotations

import io
import math

__all__ = ["tune_pngs"]


def amplitude_units(units: str) -> tuple[str, float]:
    """Display unit and factor for a tune amplitude stored in ``units`` (V → mV, m → pm)."""
    return {"V": ("mV", 1e3), "m": ("pm", 1e12)}.get(units, (units or "a.u.", 1.0))


def _limits(curves: list[dict], fac: float):
    import numpy as np

    amp = np.concatenate([np.asarray(c["amplitude"], float) * fac for c in curves]
                         + [np.asarray(c["model_amplitude"], float) * fac for c in curves
                            if c["model_amplitude"] is not None])
    pos = amp[np.isfinite(amp) & (amp > 0)]
    a_lo, a_hi = (float(np.percentile(pos, 0.5)) / 1.6, float(pos.max()) * 1.6) if pos.size else (1e-3, 1.0)
    ph = np.concatenate([np.asarray(c["phase_deg"], float) for c in curves])
    ph = ph[np.isfinite(ph)]
    p_lo, p_hi = (float(ph.min()), float(ph.max())) if ph.size else (-180.0, 180.0)
    pad = max(0.06 * (p_hi - p_lo), 5.0)
    return (a_lo, a_hi), (p_lo - pad, p_hi + pad)


def tune_pngs(curves: list[dict], label: str = "", *, dpi: int = 90) -> list[bytes]:
    """PNG bytes of amplitude and phase versus frequency, data and fitted DHO, per position."""
    if not curves:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image

    unit, fac = amplitude_units(curves[0]["units"])
    (a_lo, a_hi), (p_lo, p_hi) = _limits(curves, fac)
    f_all = np.asarray(curves[0]["frequency_hz"], float) / 1e3
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.6, 4.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    fig.subplots_adjust(left=0.115, right=0.98, top=0.92, bottom=0.11, hspace=0.07)
    a1.set_yscale("log")
    a1.set_ylim(a_lo, a_hi)
    a2.set_ylim(p_lo, p_hi)
    a2.set_xlim(f_all[0], f_all[-1])
    a1.set_ylabel(f"amplitude ({unit})")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (kHz)")
    for ax in (a1, a2):
        ax.grid(True, color="0.9", lw=0.6)
    kw = {"animated": True}
    d_amp, = a1.plot([], [], ".", ms=2.5, color="0.35", **kw)
    m_amp, = a1.plot([], [], "-", lw=1.4, color="C3", **kw)
    d_ph, = a2.plot([], [], ".", ms=2.5, color="0.35", **kw)
    m_ph, = a2.plot([], [], "-", lw=1.4, color="C3", **kw)
    marks = {key: [ax.axvline(f_all[0], color=c, ls=ls, lw=1, **kw) for ax in (a1, a2)]
             for key, c, ls in (("resonance_hz", "C0", "--"), ("antiresonance_hz", "#cc3399", ":"))}
    title = fig.text(0.5, 0.955, "", ha="center", va="center", fontsize=9, **kw)
    proxies = [plt.Line2D([], [], ls="none", marker=".", color="0.35"), plt.Line2D([], [], color="C3", lw=1.4),
               plt.Line2D([], [], color="C0", ls="--"), plt.Line2D([], [], color="#cc3399", ls=":")]
    a1.legend(proxies, ["data", "DHO fit", "resonance", "antiresonance"], fontsize=7, loc="upper right")
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    out = []
    for c in curves:
        canvas.restore_region(background)
        f = np.asarray(c["frequency_hz"], float) / 1e3
        d_amp.set_data(f, np.asarray(c["amplitude"], float) * fac)
        d_ph.set_data(f, c["phase_deg"])
        model = c["model_amplitude"] is not None
        m_amp.set_data(f if model else [], np.asarray(c["model_amplitude"], float) * fac if model else [])
        m_ph.set_data(f if model else [], c["model_phase_deg"] if model else [])
        drawn = [d_amp, m_amp, d_ph, m_ph]
        for key, lines in marks.items():
            v = c[key]
            if v is not None and math.isfinite(v):
                for ln in lines:
                    ln.set_xdata([v / 1e3, v / 1e3])
                drawn += lines
        fr = c["resonance_hz"]
        state = (f"resonance {fr / 1e3:.3f} kHz" if fr is not None and math.isfinite(fr)
                 else "resonance not resolved (f0, Q from the neighbours)")
        title.set_text(f"{label + ' — ' if label else ''}tune at {c['position_um']:.2f} µm: {state}")
        for art in drawn:
            art.axes.draw_artist(art)
        fig.draw_artist(title)
        rgba = np.asarray(canvas.buffer_rgba())
        buf = io.BytesIO()
        # a line plot needs few colours: a 64-colour palette PNG is a third of the size, as sharp
        Image.fromarray(rgba[..., :3]).quantize(64, method=Image.Quantize.FASTOCTREE).save(buf, format="png")
        out.append(buf.getvalue())
    plt.close(fig)
    return out
