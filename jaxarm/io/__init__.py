"""Files, reports and figures: atomic writes, CSV, Markdown tables and statistics, plots
(matplotlib is loaded when the first figure is drawn, and no backend is set)."""

from ._plots import case_figures as case_figures
from ._plots import plot_cdfs as plot_cdfs
from ._plots import plot_sensitivity as plot_sensitivity
from ._report import results_table as results_table
from ._report import summarize as summarize
from ._report import worst_runs as worst_runs
from ._store import chunk_files as chunk_files
from ._store import folder_lock as folder_lock
from ._store import open_folder as open_folder
from ._store import read_variants_csv as read_variants_csv
from ._store import sweep_id as sweep_id
from ._store import write_chunk as write_chunk

__all__ = [
    "case_figures",
    "chunk_files",
    "folder_lock",
    "open_folder",
    "plot_cdfs",
    "plot_sensitivity",
    "read_variants_csv",
    "results_table",
    "summarize",
    "sweep_id",
    "worst_runs",
    "write_chunk",
]
