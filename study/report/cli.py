"""``python -m study report``: the study's documents from the committed result files, never typed by hand.

    python -m study report [study] [results_dir=results] [out=docs/results.md] [readme=README.md]
        [protocol=configs/study/protocol.yaml]
        docs/results.md opens with the protocol section: the headline tables from the protocol cells only
        (study.protocol: sealed layouts, the protocol's recipe, a clean training commit), with crossed-bootstrap
        intervals (study.report.intervals); then the Faults section from <results_dir>/faults/ (python -m study
        faults: success and retention per fault and level, results_faults.png, the issue's goals: study.report.faults);
        every other cell file is exploratory and follows, as it always read:
        every cell file <results_dir>/<task>/<regime>/<method>/seed<S>.json -> (per task and
        regime: methods x regions, successes averaged over seeds, mean +- s.e. over the five regions, the
        seeds and training time of each row), the bar chart beside it (results.png), the learning curves and
        success vs demonstrations when their files exist, the RGB-only VGGT tables (results/vggt_bench/),
        and the README's headline table between its study markers (readme= to skip)
    python -m study report table FILE.json ...      one row per results file (eval.py results_file=...)
    python -m study report offsets FILE.json ...    success vs the cameras' offset from the fixed pair (deg)
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from argus.cli import HELP, parse_kv, run
from argus.io import atomic_write_text
from argus_bench.evaluate import LAYOUTS
from study.protocol import load_protocol, split_protocol
from study.report.cells import Cell, demos_points, load_cells, load_curves
from study.report.intervals import METHOD_LINE
from study.report.protocol_tables import protocol_markdown, summaries_markdown
from study.report.charts import curves_figure, demos_figure, study_figure
from study.report.faults import faults_markdown
from study.report.readme import rewrite_block
from study.report.reconstruction import committed_checkpoints, reconstruction_markdown
from study.report.tables import curves_markdown, demos_markdown, headline_markdown, offset_table, report, study_markdown

__all__ = ["main", "study_report"]

STUDY_ARGS = {"results_dir": "results", "out": "docs/results.md", "readme": "README.md", "protocol": ""}

TITLE = "# Results: the viewpoint study"
EXPLORATORY = "# Exploratory (not protocol)"


def _exploratory(cell: Cell) -> Cell:
    """An exploratory cell of another family than the shared one gets a regime of its own in the tables
    (``fixed, sealed layouts``): never averaged with the shared family's cells of the same seed."""
    return cell if cell.result.layouts == "shared" else replace(cell, regime=f"{cell.regime}, {cell.result.layouts} layouts")


def study_report(results_dir: str | Path = "results", out: str | Path = "docs/results.md",
                 readme: str | Path | None = None, protocol: str | Path | None = None) -> tuple[Path, Path]:
    """Write ``out`` (markdown) and ``<out stem>.png`` (the chart; ``_curves`` / ``_demos`` PNGs when those
    files exist) from the cell files in ``results_dir``; with ``readme``, also rewrite its headline block.

    ``out`` holds the protocol section (the protocol cells of ``protocol``, default ``configs/study/protocol.yaml``),
    then the exploratory one: every other cell, in the tables the report has always made (the chart and the README
    block are those cells' until protocol cells exist; then the README's headline is the protocol cells')."""
    every = load_cells(results_dir, LAYOUTS)
    if not every:
        raise ValueError(f"results_dir {str(results_dir)!r} holds no cell files <task>/<regime>/<method>/seed<S>.json")
    spec = load_protocol(protocol or None)
    chosen, rest = split_protocol(every, spec)
    cells = [_exploratory(c) for c, _ in rest]
    out = Path(out)
    head = [TITLE, "", METHOD_LINE, "", *protocol_markdown(chosen, spec)]
    apart = [(c, why) for c, why in rest if c.result.layouts != "shared"]
    if apart:  # sealed cells that miss the protocol: say why, each
        head += ["Cells of other layout families that miss the protocol (in the exploratory tables):", "",
                 *(f"- `{c.path.as_posix()}`: {'; '.join(why)}" for c, why in apart), ""]
    head += faults_markdown(results_dir, out.with_name(out.stem + "_faults.png"))  # the fault sweep's files (results/faults/)
    png = study_figure(cells or chosen, out.with_suffix(".png"))
    if not cells:
        atomic_write_text("\n".join(head + [EXPLORATORY, "", "None: every cell file is a protocol cell."]) + "\n", out)
        if readme is not None:
            _readme(readme, chosen, spec, cells, out, png)
        return out, png
    md = study_markdown(cells, chart=png.name)
    curves, training = load_curves(results_dir), load_curves(results_dir, cameras="training")
    if curves:
        cpng = curves_figure(curves, out.with_name(out.stem + "_curves.png"), training)
        md += "\n" + curves_markdown(curves, cpng.name, training)
    demos = demos_points(cells)
    if demos:
        dpng = demos_figure(demos, out.with_name(out.stem + "_demos.png"))
        md += "\n" + demos_markdown(demos, dpng.name)
    recs = sorted((Path(results_dir) / "vggt_bench").glob("*.json"))
    if recs:
        committed = committed_checkpoints()  # each 25 MB file hashed once, not per results file
        md += "\n## RGB only: the benchmark's VGGT against sensor depth\n\n" + "\n".join(
            reconstruction_markdown(r, committed) for r in recs)
    if not md.startswith(TITLE + "\n"):
        raise ValueError(f"study_markdown must open with {TITLE!r}; got {md.splitlines()[0]!r}")
    atomic_write_text("\n".join(head) + "\n" + EXPLORATORY + md[len(TITLE):], out)  # the exploratory tables as they always read
    if readme is not None:
        _readme(readme, chosen, spec, cells, out, png)
    return out, png


def _readme(readme: str | Path, chosen: list[Cell], spec, cells: list[Cell], out: Path, png: Path) -> None:
    """The README's block: the protocol's summary tables once protocol cells exist, else the exploratory headline."""
    if chosen:
        body = (f"{summaries_markdown(chosen, spec)}\n\n{METHOD_LINE} Per task, the goals and the exploratory results: "
                f"[{out.as_posix()}]({out.as_posix()}).")
    else:
        body = f"{headline_markdown(cells, out.as_posix())}\n\n![success per region]({png.as_posix()})"
    rewrite_block(readme, body)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] and args[0] in HELP:
        print(__doc__)
        return 0

    def body() -> None:
        if args and args[0] in ("table", "offsets"):
            print((report if args[0] == "table" else offset_table)(args[1:]))
        elif args and args[0].endswith(".json"):  # the older spelling: results files alone
            print(report(args))
        else:
            kv = parse_kv(args[1:] if args and args[0] == "study" else args, STUDY_ARGS)
            md, png = study_report(kv["results_dir"], kv["out"], kv["readme"] or None, kv["protocol"] or None)
            print(f"wrote {md} and {png}")

    return run(body)
