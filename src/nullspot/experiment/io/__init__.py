"""Instrument files: Asylum Igor-text tunes, Igor binary-wave images, sweep logs, and the
collections of them that make a sweep.

=================  ============================================  =================================
module             concept                                       public names
=================  ============================================  =================================
``names``          fields of Asylum file names                   ``position_from_name``,
                                                                 ``index_from_name``,
                                                                 ``load_from_name``
``note``           wave-note codec (``key: value\\r…``)           ``parse_note``, ``format_note``,
                                                                 ``format_value``
``text``           decoding and line endings of text files       ``read_text``, ``split_lines``,
                                                                 ``decode``
``igor_text``      Igor-text tunes                               ``read_tune``, ``write_tune``
``ibw``            .ibw PFM images and their layers              ``read_ibw``, ``write_ibw``,
                                                                 ``find_layers``, ``SCANS``
``sweep_log``      the laser-sweep log CSV                       ``read_log``, ``write_log``,
                                                                 ``find_log``, ``LOG_COLUMNS``
``files``          collections of files with positions           ``collect_files``,
                                                                 ``load_tunes``, ``load_images``,
                                                                 ``SweepFiles``,
                                                                 ``FileCollection``
=================  ============================================  =================================

Nothing here imports xarray, pandas or igor2 at import time; the readers import them when called.
"""

from .files import FileCollection, SweepFiles, collect_files, load_images, load_tunes
from .ibw import SCANS, find_layers, read_ibw, write_ibw
from .igor_text import read_tune, write_tune
from .names import index_from_name, load_from_name, position_from_name
from .note import format_note, format_value, parse_note
from .sweep_log import LOG_COLUMNS, find_log, read_log, write_log

__all__ = [
    "FileCollection", "LOG_COLUMNS", "SCANS", "SweepFiles", "collect_files", "find_layers",
    "find_log", "format_note", "format_value", "index_from_name", "load_from_name", "load_images",
    "load_tunes", "parse_note", "position_from_name", "read_ibw", "read_log", "read_tune",
    "write_ibw", "write_log", "write_tune",
]
