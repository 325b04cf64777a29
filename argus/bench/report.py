"""Tables from committed evaluation results: ``python -m argus.bench.report results/<dir>/*.json``.

Each file is a ``results.json`` written by :func:`argus.bench.evaluate.evaluate_policy` (``eval.py
results_file=...``); the table is the paper's layout (successes out of K per region, mean +- s.e.),
one row per file, with the training wall time and step when the file records them. Tables are
made from these files, never typed.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from argus.bench.evaluate import EvalResult, markdown_table


def report(paths: Sequence[str]) -> str:
    """Markdown table of the results files, then one line per file with what produced it."""
    if not paths:
        raise ValueError("paths must name at least one results.json; got none")
    results = [EvalResult.load(p) for p in paths]
    for p, r in zip(paths, results):  # a row per file, named by it (files of one method differ in version / seed)
        r.method = Path(p).stem
    lines = [markdown_table(results), ""]
    for p, r in zip(paths, results):
        t = r.timing or {}
        what = [f"{r.task}"]
        if t.get("step") is not None:
            what.append(f"step {t['step']}")
        if t.get("train_seconds"):
            what.append(f"trained {t['train_seconds'] / 60:.1f} min")
        if t.get("env_steps_per_s"):
            what.append(f"eval {t['env_steps_per_s']:.1f} env steps/s x {t.get('num_envs')} envs")
        if t.get("machine"):
            what.append(str(t["machine"]))
        lines.append(f"- `{p}`: " + ", ".join(what))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        print(report(list(sys.argv[1:] if argv is None else argv)))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
