"""A single frequency–position map as PNG (for `nullspot map --png`)."""

from __future__ import annotations

import numpy as np

from .common import GREEN, new


def map_png(ds, path, length: float) -> None:
    import matplotlib.pyplot as plt

    fig, axes = new(1, 4, figsize=(13, 3.4))
    f = ds.frequency.values / 1e3
    fcr = ds.attrs["f_cr_hz"] / 1e3
    panels = [(ds.slope_amplitude.values, ds.x.values, "slope amplitude (log10 rad)", True),
              (ds.slope_phase.values, ds.x.values, "slope phase (deg)", False),
              (ds.z_zoom_amplitude.values, ds.x_zoom.values, "displacement near tip (log10 m)", True),
              (ds.z_zoom_phase.values, ds.x_zoom.values, "displacement phase near tip (deg)", False)]
    for ax, (v, x, title, log) in zip(axes, panels):
        img = np.log10(np.maximum(v, 1e-5 * v.max())) if log else v
        im = ax.pcolormesh(x / length, f, img, shading="auto", cmap="viridis" if log else "twilight", rasterized=True)
        fig.colorbar(im, ax=ax, pad=0.01)
        ax.axhline(fcr, color="w", ls=":")
        ax.axvline(ds.attrs["contact_x_over_l"], color="w", ls=":")
        ax.set_title(title)
        ax.set_xlabel("x/L")
    for key, ax_i, marker in (("s_ns_x_over_l", (0, 1), "o"), ("d_ns_x_over_l", (2, 3), "D")):
        if np.isfinite(ds.attrs[key]):
            for i in ax_i:
                axes[i].plot(ds.attrs[key], fcr, marker, color=GREEN, mec="w", ms=7)
    axes[0].set_ylabel("drive frequency (kHz)")
    fig.suptitle(f"frequency–position map: {ds.attrs.get('model')} ({ds.attrs.get('tip_model')} tip), "
                 f"k1 = {ds.attrs.get('contact_normal_stiffness'):g} N/m; ● S-NS, ◆ D-NS, dotted: f_CR and tip")
    fig.savefig(path)
    plt.close(fig)
