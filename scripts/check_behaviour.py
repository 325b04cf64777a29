"""Behaviour fixture of the refactors: the training losses of a short run and a few closed-loop episodes, for one
DP + ARGUS and one plain DP configuration, at a fixed seed on one thread.

    python scripts/check_behaviour.py record tests/data/behaviour_fixture.json   # before a refactor
    python scripts/check_behaviour.py compare tests/data/behaviour_fixture.json  # after it: exact, or the diff

A script and not a test: float results are exact only on the same machine and thread count (CI runs elsewhere).
It drives the command line (train.py, eval.py), so it checks what a user runs, across renames of the modules below.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROWS = ("dp_argus", "dp_none")
STEPS = 40


def _tabletop_group() -> str:
    """The tabletop's config name (``bench`` before the rename to ``tabletop``)."""
    return "tabletop" if (REPO / "configs" / "dataset" / "tabletop.yaml").is_file() else "bench"


def _run(cmd: list[str]) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{r.stderr[-3000:]}")


def measure(work: Path) -> dict:
    """Train each row STEPS steps on 4 fixed-regime pick_place demonstrations at 32 px, then run 2 episodes of 25 steps
    in regions a and c from the EMA weights; returns the losses and the episodes."""
    g = _tabletop_group()
    data = work / "data"
    out: dict = {}
    for row in ROWS:
        run = work / row
        _run([sys.executable, "train.py", "experiment=cpu", f"row={row}", f"dataset={g}", "dataset.task=pick_place",
              "dataset.regime=fixed", f"dataset.root={data}", "dataset.generate.episodes=4", "dataset.generate.image_size=32", *(["dataset.generate_missing=true"] if g == "tabletop" else []),
              "dataset.canonical.image_size=[40,40]", f"steps={STEPS}", "batch_size=16", "optim.warmup_steps=5", "save_freq=20",
              "keep_freq=0", "log_freq=1", "progress=false", "seed=0", f"hydra.run.dir={run}"])
        losses = [json.loads(line)["loss"] for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
        ev = run / "eval"
        _run([sys.executable, "eval.py", f"checkpoint={run}/checkpoints/last.pt", "env.regions=[a,c]",
              "env.episodes_per_region=2", "env.max_steps=25", "env.videos_per_region=0", "progress=false",
              f"hydra.run.dir={ev}"])
        res = json.loads((ev / "results.json").read_text())
        eps = [{k: e[k] for k in ("region", "k", "success", "steps", "final_state")} for e in res["episodes"]]
        out[row] = {"losses": losses, "episodes": eps}
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print("usage: python scripts/check_behaviour.py record|compare FILE", file=sys.stderr)
        return 2
    mode, path = argv[0], Path(argv[1])
    with tempfile.TemporaryDirectory(prefix="argus_behaviour_") as tmp:
        got = measure(Path(tmp))
    if mode == "record":
        path.write_text(json.dumps(got, indent=1) + "\n")
        print(f"recorded {path}: " + ", ".join(f"{r}: {len(v['losses'])} losses, last {v['losses'][-1]:.6f}, "
                                              f"{sum(e['success'] for e in v['episodes'])}/{len(v['episodes'])} successes"
                                              for r, v in got.items()))
        return 0
    want = json.loads(path.read_text())
    bad = 0
    for row in ROWS:
        same_l = want[row]["losses"] == got[row]["losses"]
        same_e = want[row]["episodes"] == got[row]["episodes"]
        first = next((i for i, (a, b) in enumerate(zip(want[row]["losses"], got[row]["losses"])) if a != b), None)
        print(f"{row}: losses {'identical' if same_l else f'differ from step {first}'} ({len(got[row]['losses'])} steps, "
              f"last {got[row]['losses'][-1]:.8f}); episodes {'identical' if same_e else 'differ'} "
              f"({sum(e['success'] for e in got[row]['episodes'])}/{len(got[row]['episodes'])} successes)")
        bad += not (same_l and same_e)
    return int(bad > 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
