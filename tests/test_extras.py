"""Every package's third-party imports are declared by what installs it (issue 21: extras leaks).

Each module's imports are read from its AST (function bodies included, as ``test_architecture``), mapped
to distributions with ``importlib.metadata.packages_distributions()`` (PIL -> pillow, yaml -> PyYAML,
hydra -> hydra-core) and checked against the requirements that install the package:

- ``argus``: the project's dependencies (its two command-line tools: ``[tools]``, see ``TOOLS``);
- ``argus_bench``: dependencies + ``[bench]``; ``training``: dependencies + ``[training]``;
- ``policies``, ``runner`` (and ``train.py`` / ``eval.py``): dependencies + ``[policies]`` (which pulls ``[bench]`` and
  ``[training]``); ``study`` (run from a checkout after ``make install``): ``[all]``;
- the LeRobot plugin: its own pyproject's dependencies.

``argus-robot[...]`` inside an extra is resolved from ``pyproject.toml`` recursively. A declared
distribution brings what its installed metadata requires (``importlib.metadata.requires``, extras and
markers evaluated, transitively): what ``pip install`` would bring, not what happens to be in this venv.
Imports under ``try: ... except ImportError`` are optional and skipped.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from functools import cache
from importlib.metadata import PackageNotFoundError, packages_distributions, requires
from pathlib import Path

from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
PLUGIN_DIR = REPO / "plugins" / "lerobot_policy_argus"
PLUGIN = tomllib.loads((PLUGIN_DIR / "pyproject.toml").read_text())["project"]
FIRST_PARTY = {"argus", "argus_bench", "training", "policies", "runner", "study", "lerobot_policy_argus"}

INSTALLED_BY: dict[str, list[str]] = {
    "argus": ["argus-robot"],
    "argus_bench": ["argus-robot[bench]"],
    "training": ["argus-robot[training]"],
    "policies": ["argus-robot[policies]"],
    "runner": ["argus-robot[policies]"],
    "train.py": ["argus-robot[policies]"],
    "eval.py": ["argus-robot[policies]"],
    "study": ["argus-robot[all]"],
    "plugins/lerobot_policy_argus/lerobot_policy_argus": list(PLUGIN["dependencies"]),
}
"""Source (package folder or script) -> the requirements that install what it needs."""

TOOLS = {"argus.calibration": "argus-robot[tools]", "argus.demo": "argus-robot[tools]"}
"""argus modules that are command-line tools with their own extra: ``python -m argus.calibration``
(LeRobot datasets: lerobot[dataset], PyYAML, pillow) and ``python -m argus.demo`` (PNGs: pillow)."""

REACHED_ONLY_WITH: dict[tuple[str, str], str] = {
    ("argus.reconstruction.vggt", "omegaconf"): "converts a config the caller passes as an omegaconf DictConfig",
}
"""(module, import) pairs run only when the caller already holds an object of that library."""


def norm(name: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _own_extra(req: Requirement) -> bool:
    return norm(req.name) == norm(PROJECT["name"])


@cache
def _dist_requires(dist: str, extras: frozenset[str]) -> tuple[Requirement, ...]:
    try:
        reqs = [Requirement(r) for r in requires(dist) or []]
    except PackageNotFoundError:  # declared but not installed here (e.g. an optional extra's package)
        return ()
    env = [{"extra": e} for e in sorted(extras | {""})]
    return tuple(r for r in reqs if r.marker is None or any(r.marker.evaluate(e) for e in env))


def _applies(reqs: list[str]) -> list[Requirement]:
    rs = [Requirement(r) for r in reqs]
    return [r for r in rs if r.marker is None or r.marker.evaluate({"extra": ""})]


def declared(reqs: list[str]) -> set[str]:
    """Normalised names of the distributions ``reqs`` install: the project's extras resolved from
    pyproject.toml, every other distribution with its metadata's requirements, transitively."""
    return set(_declared(tuple(reqs)))


@cache
def _declared(reqs: tuple[str, ...]) -> frozenset[str]:
    out: set[str] = set()
    seen: set[tuple[str, frozenset[str]]] = set()
    todo = _applies(list(reqs))  # markers are evaluated where a requirement comes from
    while todo:
        r = todo.pop()
        key = (norm(r.name), frozenset(r.extras))
        if key in seen:
            continue
        seen.add(key)
        if _own_extra(r):
            todo += _applies(PROJECT["dependencies"])
            for e in r.extras:
                if e not in PROJECT["optional-dependencies"]:
                    raise AssertionError(f"{r} names an extra pyproject.toml does not define")
                todo += _applies(PROJECT["optional-dependencies"][e])
            continue
        out.add(key[0])
        todo += _dist_requires(r.name, key[1])
    return frozenset(out)


@cache
def _import_names() -> dict[str, list[str]]:
    return packages_distributions()


def _catches_import_error(h: ast.ExceptHandler) -> bool:
    names = [] if h.type is None else (h.type.elts if isinstance(h.type, ast.Tuple) else [h.type])
    return h.type is None or any(isinstance(n, ast.Name) and n.id in ("ImportError", "ModuleNotFoundError") for n in names)


def third_party_imports(source: str) -> dict[str, int]:
    """Top-level third-party module names imported by ``source`` (anywhere, optional imports excluded) -> line."""
    tree = ast.parse(source)
    optional = {id(n) for t in ast.walk(tree) if isinstance(t, ast.Try) and any(map(_catches_import_error, t.handlers))
                for s in t.body for n in ast.walk(s)}
    out: dict[str, int] = {}
    for node in ast.walk(tree):
        if id(node) in optional:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for n in names:
            top = n.split(".", 1)[0]
            if top not in sys.stdlib_module_names and top not in FIRST_PARTY and top != "__future__":
                out.setdefault(top, node.lineno)
    return out


def leaks(module: str, source: str, reqs: list[str]) -> list[str]:
    """What ``module`` imports that ``reqs`` do not install, as readable lines."""
    have, dists = declared(reqs), _import_names()
    bad = []
    for top, line in sorted(third_party_imports(source).items()):
        if (module, top) in REACHED_ONLY_WITH:
            continue
        provided = [norm(d) for d in dists.get(top, [])]
        if not provided:
            bad.append(f"{module}:{line} imports {top!r}, which no installed distribution provides")
        elif not have & set(provided):
            bad.append(f"{module}:{line} imports {top!r} ({'/'.join(dists[top])}), not installed by {reqs}")
    return bad


def _modules(src: str) -> list[tuple[str, Path]]:
    p = REPO / src
    files = [p] if p.is_file() else sorted(p.rglob("*.py"))
    base = p.parent if p.is_dir() else REPO
    return [(".".join(f.relative_to(base).with_suffix("").parts).removesuffix(".__init__"), f) for f in files]


def test_every_package_imports_only_what_installs_it():
    bad = []
    for src, reqs in INSTALLED_BY.items():
        mods = _modules(src)
        assert mods, src
        for mod, path in mods:
            bad += leaks(mod, path.read_text(), list(reqs) + ([TOOLS[mod]] if mod in TOOLS else []))
    assert bad == [], "imports not declared by what installs the package (pyproject.toml):\n" + "\n".join(bad)


def test_the_exceptions_are_still_needed_and_real():
    # a tool listed in TOOLS that the core dependencies cover would hide nothing: drop it from the list
    for mod, extra in TOOLS.items():
        path = dict(_modules("argus"))[mod]
        assert leaks(mod, path.read_text(), ["argus-robot"]), f"{mod} needs no {extra}: remove it from TOOLS"
    for (mod, top), why in REACHED_ONLY_WITH.items():
        assert top in third_party_imports(dict(_modules("argus"))[mod].read_text()), (mod, top, why)


def test_the_checker_resolves_names_and_catches_a_leak():
    dists = _import_names()
    assert "pillow" in {norm(d) for d in dists["PIL"]} and "hydra-core" in {norm(d) for d in dists["hydra"]}
    core, bench, pol = declared(["argus-robot"]), declared(["argus-robot[bench]"]), declared(["argus-robot[policies]"])
    assert {"torch", "kornia", "numpy"} <= core and "mujoco" not in core and "lerobot" not in core
    assert {"mujoco", "lerobot", "datasets"} <= bench  # datasets: through lerobot[dataset]
    assert bench <= pol and {"hydra-core", "diffusers", "omegaconf"} <= pol  # omegaconf: also through hydra-core
    src = "import numpy\n\ndef f():\n    import mujoco.viewer\n    from PIL import Image\n" \
          "try:\n    import matplotlib\nexcept ImportError:\n    pass\n"
    assert third_party_imports(src) == {"numpy": 1, "mujoco": 4, "PIL": 5}
    found = leaks("argus.fake", src, ["argus-robot"])
    assert len(found) == 2 and "'PIL'" in found[0] and "'mujoco'" in found[1]
    assert leaks("argus_bench.fake", src, ["argus-robot[bench]"]) == []
