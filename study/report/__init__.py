"""Tables and figures of the study from committed result files (``python -m study report``), by job:

- :mod:`~study.report.cells`: the result-file layout and loading, seed averages, learning curves, demonstration counts;
- :mod:`~study.report.tables`: the markdown (``docs/results.md``, the README headline, per-file and offset tables);
- :mod:`~study.report.charts`: the bar chart, learning curves and success-vs-demonstrations figures;
- :mod:`~study.report.protocol_tables`: the protocol section, from protocol cells only (:mod:`study.protocol`);
- :mod:`~study.report.intervals`: its crossed bootstrap over seeds and layouts (paired differences and ratios);
- :mod:`~study.report.faults`: the Faults section, from the fault sweep's files (``results/faults/``): success and retention;
- :mod:`~study.report.readme`: the README's headline block between its markers;
- :mod:`~study.report.reconstruction`: the RGB-only VGGT tables (checkpoint hash, scale error by rotation);
- :mod:`~study.report.cli`: :func:`study_report` (all of it into ``docs/``) and the command line.

Row labels and order come from the study rows (``configs/row/``, :mod:`study.rows`).
"""

from study.report.cells import (Cell, MethodRow, cell_path, demos_points, is_demos_regime, load_cells, load_curves,
                                passes_to, speedup, success_at, summarise)
from study.report.charts import curves_figure, demos_figure, faults_figure, study_figure
from study.report.cli import main, study_report
from study.report.faults import faults_markdown, load_fault_files
from study.report.readme import README_END, README_START, rewrite_block
from study.report.reconstruction import (ROTATION_BINS_DEG, committed_checkpoints, committed_sha256,
                                         reconstruction_markdown, scale_by_rotation_markdown)
from study.report.tables import (GOALS, camera_offset_deg, curves_markdown, demos_markdown, goals_markdown,
                                 headline_markdown, offset_table, report, study_markdown)

__all__ = ["GOALS", "README_END", "README_START", "ROTATION_BINS_DEG", "Cell", "MethodRow", "camera_offset_deg", "cell_path",
           "committed_checkpoints", "committed_sha256", "curves_figure", "curves_markdown", "demos_figure", "demos_markdown",
           "demos_points", "faults_figure", "faults_markdown", "load_fault_files",
           "goals_markdown", "headline_markdown", "is_demos_regime", "load_cells", "load_curves", "main", "offset_table", "passes_to",
           "reconstruction_markdown", "report", "rewrite_block", "scale_by_rotation_markdown", "speedup", "study_figure", "success_at",
           "study_markdown", "study_report", "summarise"]
