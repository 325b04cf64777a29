"""One command-line style for the tools (argus.cli): ``key=value`` arguments, a bad one is exit code 2 with one
``error:`` line on stderr, ``help`` / ``-h`` prints the usage with exit 0, and good arguments parse to typed values
(checked through each tool's ``parse_args``, without running its body)."""

from __future__ import annotations

import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import torch

from argus.cli import convert, parse_typed, run, run_tool, to_bool, to_device, to_float, to_int, to_list

REPO = Path(__file__).resolve().parents[1]


def _tool(name: str) -> ModuleType:
    """A tool's module: ``pkg.mod`` imported, or ``perf/<script>.py`` loaded from its file."""
    if name.endswith(".py"):
        spec = importlib.util.spec_from_file_location(f"_bench_{Path(name).stem}", REPO / name)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    return importlib.import_module(name)


BAD = {  # tool -> arguments it must refuse (no '=', an unknown key, a bad value)
    "argus.demo": [["--out", "x"], ["outdir=x"], ["device=gpu"]],
    "argus.calibration": [["inspect", "root=x"], ["check", "root"], ["check", "root=a", "out=b", "frames=two"]],
    "argus_bench.generate": [["episodes"], ["tasks=stack"], ["episodes=ten"], ["benchmark=metaworld", "task=x"]],
    "argus_bench.raycast": [["root"], ["root=x", "sizes=3"], ["root=x", "episodes=0"], ["episodes=2"]],
    "runner.view_cache": [["shard=x"], ["merge=maybe"], ["nonsense=1"], ["foo"], ["shard=3", "num_shards=2"]],
    "perf/render.py": [["--repeat", "3"], ["repeats=3"], ["repeat=0"], ["device=tpu"]],
    "perf/eval.py": [["--envs", "2"], ["env=2"], ["steps=many"]],
    "perf/sim.py": [["--write"], ["writes=true"], ["write=perhaps"]],
    "perf/train.py": [["--steps", "3"], ["stepz=3"], ["steps=x"], ["warmup=30"]],
    "perf/vggt.py": [["--compile"], ["view=3"], ["compile=maybe"], ["config=/nonexistent.json"]],
    "perf/canonical.py": [["size"], ["sizes=3"], ["canonical=wide"]],
    "perf/region_warp.py": [["region"], ["regions=a"], ["region=z"], ["pairs=1.5"]],
}


@pytest.mark.parametrize("tool,args", [(t, a) for t, bad in BAD.items() for a in bad])
def test_a_bad_argument_is_exit_2_and_one_error_line(tool, args, capsys):
    rc = _tool(tool).main(args)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: "), (rc, err)
    assert out == ""


@pytest.mark.parametrize("tool", list(BAD))
@pytest.mark.parametrize("flag", ["help", "-h"])
def test_help_prints_the_usage_and_exits_0(tool, flag, capsys):
    assert _tool(tool).main([flag]) == 0
    out, err = capsys.readouterr()
    assert "python" in out and "=" in out and err == "", (out, err)


def test_good_arguments_parse_to_typed_values(tmp_path):
    demo = _tool("argus.demo").parse_args([f"out={tmp_path}", "device=cpu"])
    assert demo == {"out": tmp_path, "device": torch.device("cpu")}
    gen = _tool("argus_bench.generate").parse_args(["benchmark=tabletop", "task=stack", "episodes=3", f"root={tmp_path}",
                                                    "--video=true", "+seed=4"])
    assert (gen.task, gen.episodes, gen.root, gen.video, gen.seed) == ("stack", 3, str(tmp_path), True, 4)
    syn = _tool("argus_bench.raycast").parse_args([f"root={tmp_path}", "episodes=2", "regime=diverse"])
    assert (syn["root"], syn["episodes"], syn["steps"], syn["regime"]) == (str(tmp_path), 2, 24, "diverse")
    own, cfg = _tool("runner.view_cache").parse_args(["preprocess=none", "shard=1", "num_shards=3", "merge=true",
                                                   "batch_size=4"])
    assert own == {"shard": 1, "num_shards": 3, "merge": True, "batch_size": 4, "device": "auto"}
    assert cfg.preprocess._target_ == "policies.preprocess.NonePreprocess"
    assert _tool("perf/render.py").parse_args(["repeat=3", "device=cpu"]) == {"repeat": 3, "devices": [torch.device("cpu")]}
    ev = _tool("perf/eval.py").parse_args(["envs=4", "threads=1"])
    assert (ev["envs"], ev["steps"], ev["threads"]) == (4, 40, 1)
    sim = _tool("perf/sim.py").parse_args(["write=true", "episodes=3", "json=x.json"])
    assert (sim.write, sim.episodes, sim.workers, sim.json) == (True, 3, -1, "x.json")
    tr = _tool("perf/train.py").parse_args(["steps=8", "warmup=2", "batch_size=4", "policy.down_dims=[16,32]"])
    assert (tr.steps, tr.warmup, tr.batch_size, tr.root, tr.overrides) == (8, 2, 4, None, ["policy.down_dims=[16,32]"])
    vg = _tool("perf/vggt.py").parse_args(["device=cpu", "views=3", "compile=true",
                                                 f"config={REPO / 'tests/data/vggt/tiny/config.json'}"])
    assert (vg.device, vg.views, vg.compile, vg.repeats, vg.weights) == (torch.device("cpu"), 3, True, None, None)
    assert _tool("perf/canonical.py").parse_args(["canonical=perspective", "layouts=2"]) == \
        {"canonical": "perspective", "size": 64, "layouts": 2}
    assert _tool("perf/region_warp.py").parse_args(["region=b", "pairs=10"]) == \
        {"region": "b", "pairs": 10, "size": 64, "seed": 0}


def test_a_benchmark_script_from_the_shell():
    r = subprocess.run([sys.executable, "perf/region_warp.py", "pairs=ten"], cwd=REPO, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.strip() == "error: pairs must be an integer; got 'ten'", r.stderr[-2000:]


def test_typed_values():
    assert [to_bool("x", v) for v in ("true", "No", "1", "off")] == [True, False, True, False]
    assert to_int("n", " 7 ") == 7 and to_float("lr", "1e-4") == 1e-4
    assert to_list("cams", "[cam0, cam1]") == ["cam0", "cam1"] and to_list("ids", "0,1,2", int) == [0, 1, 2]
    assert to_list("ids", "[]", int) == []
    assert convert("a", "3", 1.0) == 3.0 and convert("a", "none", int) is None and convert("a", "x,y", ("p",)) == ["x", "y"]
    assert to_device("device", "cpu") == torch.device("cpu")
    got = parse_typed(["a=2", "b=false", "c=0.5"], {"a": 1, "b": True, "c": float, "d": int, "e": "s"})
    assert got == {"a": 2, "b": False, "c": 0.5, "d": None, "e": "s"}
    for fn, args, msg in [(to_bool, ("flag", "maybe"), "flag must be true or false; got 'maybe'"),
                          (to_int, ("n", "1.5"), "n must be an integer; got '1.5'"),
                          (to_int, ("n", "0", 1), "n must be >= 1; got 0"),
                          (to_float, ("lr", "nan"), "lr must be a number; got 'nan'"),
                          (to_list, ("ids", "1,x", int), "ids must be an integer; got 'x'"),
                          (to_device, ("device", "tpu"), "device must be auto, cpu, cuda or cuda:<i>; got 'tpu'")]:
        with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            fn(*args)
    with pytest.raises(ValueError, match="c=... is required"):
        parse_typed([], {"c": float}, required=("c",))
    assert parse_typed(["a=1"], {"a": 1, "d": int}, minimum={"a": 1, "d": 1}) == {"a": 1, "d": None}  # None: unchecked
    with pytest.raises(ValueError, match="a must be >= 1; got 0"):
        parse_typed(["a=0"], {"a": 1}, minimum={"a": 1})
    with pytest.raises(ValueError, match="minimum names 'z'"):
        parse_typed([], {"a": 1}, minimum={"z": 1})
    for script, bad in (("perf/eval.py", "envs=0"), ("perf/sim.py", "frames=0"), ("perf/train.py", "rounds=0"),
                        ("perf/vggt.py", "warmup=-1"), ("perf/canonical.py", "layouts=0"),
                        ("perf/region_warp.py", "size=0")):
        with pytest.raises(ValueError, match=f"{bad.split('=')[0]} must be >="):
            _tool(script).parse_args([bad])


def test_run_tool_and_run_keep_errors_to_one_line(capsys):
    def body(a: dict) -> None:
        raise ValueError("first line\nsecond line")

    assert run_tool(["x=1"], lambda argv: parse_typed(argv, {"x": 0}), body, "usage: t x=<int>") == 2
    assert capsys.readouterr().err == "error: first line second line\n"
    assert run_tool(["--help"], lambda argv: 1 / 0, body, "usage: t x=<int>\n") == 0  # help parses nothing
    assert capsys.readouterr().out == "usage: t x=<int>\n"
    assert run(lambda: 3) == 3 and run(lambda: None) == 0
