"""Experiment analysis: instrument files → spectrogram → branches → D-NS; domain contrast → D-ESBS.

Flow (this package imports the core; the core never imports it)::

    io (Igor text tunes, .ibw images, sweep logs) -> spectrogram (position × frequency)
       -> branches (complex DHO fit + antiresonance per position) -> dns (D-NS with interval)
    io (.ibw) -> contrast (segmentation, domain means, contrast) -> D-ESBS (trace/retrace/average)
    load (series over loads, f_CR saturation) ; figures (matplotlib, lazy) ; cli (register(app))

Positions stay in the coordinate they were given in (log ``position_x_um``, ``_X<nm>_`` in the
file name, or explicit), in µm.
"""

from .branches import DHOFit, fit_branches, fit_dho
from .contrast import (DESBSResult, contrast_table, d_esbs, d_esbs_from_table, domain_means,
                       load_images, read_contrast_table, segment_domains)
from .dns import DNSResult, d_ns, signed_response
from .errors import AnalysisError, DataFormatError, DataWarning
from .io import (format_note, load_tunes, parse_note, position_from_name, read_ibw, read_log,
                 read_tune, write_ibw, write_log, write_tune)
from .load import LoadSeries, analyze_load, saturation_onset
from .pipeline import SweepResult, analyze_contrast, analyze_sweep, to_netcdf
from .roots import ZeroCrossing, fit_poly, zero_crossing
from .spectrogram import spectrogram, spectrogram_from_files

__all__ = [
    "AnalysisError", "DESBSResult", "DHOFit", "DNSResult", "DataFormatError", "DataWarning",
    "LoadSeries", "SweepResult", "ZeroCrossing", "analyze_contrast", "analyze_load",
    "analyze_sweep", "contrast_table", "d_esbs", "d_esbs_from_table", "d_ns", "domain_means",
    "fit_branches", "fit_dho", "fit_poly", "format_note", "load_images", "load_tunes",
    "parse_note", "position_from_name", "read_contrast_table", "read_ibw", "read_log",
    "read_tune", "saturation_onset", "segment_domains", "signed_response", "spectrogram",
    "spectrogram_from_files", "to_netcdf", "write_ibw", "write_log", "write_tune", "zero_crossing",
]
