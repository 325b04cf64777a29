"""The import graph points one way, study -> policies -> argus_bench / training -> argus (the method), with no
cycles, function bodies included; ``import argus`` needs no simulator and no policy library."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _import_graph() -> dict[str, set[str]]:
    files = {}
    for pkg in PACKAGES:
        for p in (REPO / pkg).rglob("*.py"):
            name = ".".join(p.relative_to(REPO).with_suffix("").parts)
            files[name.removesuffix(".__init__")] = p
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):  # every import, also inside functions
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                for a in node.names:  # `from pkg import submodule` depends on the submodule itself
                    deps.add(f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in files else node.module)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[mod] = {d for d in deps if d in files and d != mod}
    return graph


PACKAGES = ("argus", "argus_bench", "policies", "study", "training")
LAYERS = {"argus": 0, "argus_bench": 1, "training": 1, "policies": 2, "study": 3}
"""Each package may import those of a lower layer (and its own), never one above or beside it: the benchmarks
and the training engine (with the VGGT trainer) both sit on the method and do not import each other."""


def _layer(mod: str) -> int:
    return LAYERS[mod.split(".", 1)[0]]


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
    g = _import_graph()
    # a package __init__ re-exporting its children is not a cycle: drop parent -> child edges
    g = {m: {d for d in ds if not d.startswith(m + ".")} for m, ds in g.items()}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(u: str) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(g[u]):
            if state.get(v) == 1:
                cycles.append(stack[stack.index(v):] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)
    assert cycles == [], f"import cycles: {cycles}"


def test_the_core_layer_needs_only_its_core_dependencies():
    """argus (reconstruction, alignment, rendering, VGGT) imports and runs with the extras' packages blocked."""
    import subprocess
    import sys

    code = """
import sys
for m in ("lerobot", "mujoco", "gymnasium", "hydra", "omegaconf", "diffusers", "wandb", "PIL", "imageio", "tqdm",
          "torchvision", "matplotlib", "policies", "argus_bench", "study", "training"):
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
