"""Experiment analysis: instrument files → spectrogram → branches → D-NS; domain contrast → D-ESBS.

Flow (this package imports the core; the core never imports it)::

    io (tunes, images, sweep logs) -> spectrogram (position × frequency)
       -> branches (complex DHO fit, nullspot.dho, + antiresonance per position) -> dns (D-NS)
    io (.ibw) -> segmentation -> domain_means -> contrast (table) -> desbs (D-ESBS)
    load (series over loads, f_CR saturation) ; pipeline (analyze_sweep, analyze_contrast)
    figures (matplotlib, lazy) ; synthetic (files with known truth) ; cli (register(app))

=================  ==========================================  ===================================
module             concept                                     public names
=================  ==========================================  ===================================
``io``             instrument files (a package: names, note,   ``read_tune``, ``write_tune``,
                   text, igor_text, ibw, sweep_log, files)     ``read_ibw``, ``write_ibw``,
                                                               ``read_log``, ``write_log``,
                                                               ``find_log``, ``load_tunes``,
                                                               ``load_images``, ``collect_files``,
                                                               ``parse_note``, ``format_note``,
                                                               ``position_from_name``, …
``spectrogram``    tunes over positions → one Dataset          ``spectrogram``,
                                                               ``spectrogram_from_files``
``branches``       resonance/antiresonance per position        ``fit_branches``
``phase_axis``     dominant phase axis, signed projection      ``dominant_phase_axis``,
                                                               ``signed_projection``
``roots``          zeros: polynomial fit with interval,        ``zero_crossing``, ``fit_poly``,
                   first sign change of samples                ``first_zero``, ``ZeroCrossing``,
                                                               ``PolyFit``
``dns``            D-NS from the branches                      ``d_ns``, ``signed_response``,
                                                               ``DNSResult``
``segmentation``   PPLN domains from phase images              ``segment_domains``, ``domain_labels``,
                                                               ``consensus_masks``, ``wall_band``
``domain_means``   signed means of the two domains             ``domain_means``
``contrast``       the domain-contrast table                   ``contrast_table``,
                                                               ``read_contrast_table``
``desbs``          D-ESBS from the contrast                    ``d_esbs``, ``d_esbs_from_table``,
                                                               ``DESBSResult``
``pipeline``       end-to-end analyses                         ``analyze_sweep``,
                                                               ``analyze_contrast``,
                                                               ``SweepResult``, ``to_netcdf``
``load``           load series, f_CR saturation                ``analyze_load``,
                                                               ``saturation_onset``, ``LoadSeries``
``errors``         errors and warnings of the analysis         ``DataFormatError``,
                                                               ``AnalysisError``, ``DataWarning``
``jsonable``       JSON-ready numbers for ``to_dict``          ``finite_or_none``
=================  ==========================================  ===================================

The DHO fit itself (``fit_dho``/``DHOFit``, re-exported here) lives in :mod:`nullspot.dho`.
Positions stay in the coordinate they were given in (log ``position_x_um``, ``_X<nm>_`` in the
file name, or explicit), in µm.

Importing this package is cheap: the names below are imported from their modules on first use
(PEP 562), so ``import nullspot.experiment.cli`` does not load xarray, pandas or scipy.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_HOMES = {
    "branches": ("fit_branches",),
    "contrast": ("contrast_table", "read_contrast_table"),
    "desbs": ("DESBSResult", "d_esbs", "d_esbs_from_table"),
    "dns": ("DNSResult", "d_ns", "signed_response"),
    "domain_means": ("domain_means",),
    "errors": ("AnalysisError", "DataFormatError", "DataWarning"),
    "io": ("format_note", "load_images", "load_tunes", "parse_note", "position_from_name",
           "read_ibw", "read_log", "read_tune", "write_ibw", "write_log", "write_tune"),
    "load": ("LoadSeries", "analyze_load", "saturation_onset"),
    "pipeline": ("SweepResult", "analyze_contrast", "analyze_sweep", "to_netcdf"),
    "roots": ("ZeroCrossing", "fit_poly", "zero_crossing"),
    "segmentation": ("segment_domains",),
    "spectrogram": ("spectrogram", "spectrogram_from_files"),
}
_ALIASES = {"DHOFit": ("nullspot.dho", "DampedOscillatorFit"),  # the fit lives in the core
            "fit_dho": ("nullspot.dho", "fit_damped_oscillator")}
_WHERE = {name: mod for mod, names in _HOMES.items() for name in names}
_WHERE.update(_ALIASES)

__all__ = sorted(_WHERE)

__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
