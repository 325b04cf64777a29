"""The import graph points one way, argus (the method) < argus_bench, training < policies (the heads) < runner (the run
machinery) < study, with no cycles: every import counts, also inside functions, and ``from pkg import X`` is an edge
to the module that defines X (a package ``__init__`` that re-exports its children depends on them, and a child that
imports its own package depends on what it takes from it). ``import argus`` needs no simulator and no policy library."""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("argus", "argus_bench", "training", "policies", "runner", "study")
LAYERS = {"argus": 0, "argus_bench": 1, "training": 1, "policies": 2, "runner": 3, "study": 4}
"""Each package may import those of a lower layer (and its own), never one above or beside it: the benchmarks
and the VGGT trainer both sit on the method and do not import each other. The entry points (train.py, eval.py,
perf/, scripts/, plugins/) sit above all of them and are imported by none."""


@lru_cache(maxsize=None)
def _modules() -> dict[str, Path]:
    files = {}
    for pkg in PACKAGES:
        for p in (REPO / pkg).rglob("*.py"):
            files[".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")] = p
    return files


@lru_cache(maxsize=None)
def _tree(mod: str) -> ast.Module:
    return ast.parse(_modules()[mod].read_text())


def _defining_module(pkg: str, name: str, seen: frozenset[str] = frozenset()) -> str:
    """The module that defines ``name`` as seen through ``pkg``: ``pkg.name`` if that is a module, else the module a
    re-export in ``pkg`` takes it from (followed), else ``pkg`` itself."""
    files = _modules()
    if f"{pkg}.{name}" in files:
        return f"{pkg}.{name}"
    if pkg not in files or pkg in seen:
        return pkg
    for node in _tree(pkg).body:
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in files:
            for a in node.names:
                if (a.asname or a.name) == name:
                    return _defining_module(node.module, a.name, seen | {pkg})
    return pkg


def _import_graph() -> dict[str, set[str]]:
    files = _modules()
    graph: dict[str, set[str]] = {}
    for mod in files:
        deps = set()
        for node in ast.walk(_tree(mod)):  # every import, also inside functions
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                for a in node.names:
                    deps.add(_defining_module(node.module, a.name))
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[mod] = {d for d in deps if d in files and d != mod}
    return graph


def _layer(mod: str) -> int:
    return LAYERS[mod.split(".", 1)[0]]


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(u: str) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(g.get(u, ())):
            if state.get(v) == 1:
                cycles.append(stack[stack.index(v):] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)
    return cycles


def test_the_layers_exist_and_the_method_has_no_application_code():
    for pkg in PACKAGES:
        assert (REPO / pkg / "__init__.py").is_file(), pkg
    assert not (REPO / "argus" / "bench").exists(), "the benchmarks live in argus_bench/"
    assert not list((REPO / "results").rglob("*.py")) and not list((REPO / "results").rglob("*.sh")), "results/ holds data only"


def test_imports_point_one_way():
    g = _import_graph()
    top = lambda m: m.split(".", 1)[0]  # noqa: E731
    upward = sorted((m, d) for m, ds in g.items() for d in ds
                    if _layer(d) > _layer(m) or (_layer(d) == _layer(m) and top(d) != top(m)))
    assert upward == [], f"modules importing a layer above their own: {upward}"


def test_no_import_cycles():
    assert _cycles(_import_graph()) == []


def test_the_cycle_check_sees_re_exports_and_function_imports():
    """The check itself: a cycle through a package's re-export and one closed inside a function are both found."""
    g = {"p": {"p.a"}, "p.a": {"p.b"}, "p.b": {"p"}}  # p re-exports a; b imports p: p -> a -> b -> p
    assert _cycles(g) == [["p", "p.a", "p.b", "p"]]
    assert _defining_module("policies", "DPConfig") == "policies.dp.configuration_dp"  # followed through two re-exports
    code = "def f():\n    from policies.base import ArgusPolicyMixin\n"
    assert any(isinstance(n, ast.ImportFrom) for n in ast.walk(ast.parse(code)))  # ast.walk reaches function bodies


def test_loading_a_head_does_not_import_the_run_machinery():
    """``policies`` (what ``from_pretrained`` and the LeRobot plugin import) pulls in neither runner/ nor study/ nor the
    training engine (only ``training.configs``, where the configs live, for the named presets)."""
    import subprocess
    import sys

    code = ("import sys, policies, policies.lerobot_pipeline\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('runner', 'study')\n"
            "             or (m.startswith('training.') and m != 'training.configs'))\n"
            "print(bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr[-2000:]


def test_the_core_layer_needs_only_its_core_dependencies():
    """argus (reconstruction, alignment, rendering, VGGT) imports and runs with the extras' packages blocked."""
    import subprocess
    import sys

    code = """
import sys
for m in ("lerobot", "mujoco", "gymnasium", "hydra", "omegaconf", "diffusers", "wandb", "PIL", "imageio", "tqdm",
          "torchvision", "matplotlib", "policies", "argus_bench", "study", "training", "runner"):
    sys.modules[m] = None  # any import of these now fails
import torch, argus
from argus.models.vggt import VGGT, VGGTConfig
cam = argus.CanonicalCamera.fit([[0, 0, 0], [1, 1, 0.5]], (0, 60), (16, 16))
layer = argus.ARGUS(argus.reconstruction.DepthReconstruction(), cam)
K = torch.tensor([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]]).expand(1, 2, 3, 3)
T = torch.stack([argus.geometry.look_at(torch.tensor([0.5, -1.0, 1.0]), torch.tensor([0.5, 0.5, 0.0]), torch.tensor([0.0, 0, 1])),
                 argus.geometry.look_at(torch.tensor([1.5, 0.5, 1.0]), torch.tensor([0.5, 0.5, 0.0]), torch.tensor([0.0, 0, 1]))])[None]
out = layer(torch.rand(1, 2, 3, 16, 16), K, T, depth=torch.full((1, 2, 16, 16), 1.2))
assert out.image.shape == (1, 3, 16, 16)
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
