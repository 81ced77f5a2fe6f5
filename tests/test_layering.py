"""The package's layering: imports flow one way, no cycles, and the core imports no ML stack.

Every module of ``formation_env`` and ``baselines`` is parsed (not imported) and each import of
a project module is checked against :data:`ALLOWED`: a layer may import only the layers listed
for it. The README's "Layout" section shows the same table as a tree.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("formation_env", "baselines")

#: Layer of a module: its first sub-package (or top-level module) inside ``formation_env``,
#: ``"root"`` for the package's ``__init__``/``__main__``, and ``"baselines"`` for the policies.
#: Each layer may import only the layers listed here (and itself).
_CORE = ("scenario", "config", "sensors", "sim", "util")
ALLOWED: dict[str, frozenset[str]] = {
    "util": frozenset(),
    "sim": frozenset({"util"}),
    "sensors": frozenset({"sim", "util"}),
    "config": frozenset({"sim", "util"}),
    "scenario": frozenset({"config", "sensors", "sim", "util"}),
    "analysis": frozenset({"sim", "util"}),
    "viz": frozenset({"analysis", "sensors", "sim", "util"}),
    "env": frozenset({*_CORE, "viz"}),
    "vector": frozenset({*_CORE, "env"}),
    "wrappers": frozenset({*_CORE, "env", "vector", "policies"}),
    "policies": frozenset({"config", "sim", "util"}),
    "integrations": frozenset({*_CORE, "env", "vector", "wrappers", "policies", "experiments"}),
    "experiments": frozenset({*_CORE, "env", "vector", "wrappers", "analysis", "viz", "policies"}),
    "cli": frozenset({"experiments", "config", "policies", "util", "integrations"}),
    "root": frozenset({"config", "env", "vector", "cli"}),
    # experiments: baselines.learned judges models with experiments.learner_eval
    "baselines": frozenset(
        {*_CORE, "env", "vector", "wrappers", "integrations", "policies", "analysis", "experiments", "root"}
    ),
}

#: Inside ``baselines``: the policy protocol below everything, each controller family apart.
BASELINES_ALLOWED: dict[str, frozenset[str]] = {
    "base": frozenset(),
    "trivial": frozenset({"base"}),
    "thesis": frozenset({"base"}),
    "scripted": frozenset({"base"}),
    "pretrained": frozenset(),
    "learned": frozenset({"base", "thesis", "trivial", "scripted"}),
}

#: Project imports inside a function that are allowed, each for an optional dependency that
#: importing the target module would load (pygame, matplotlib): ``(importer, imported)``.
LAZY_ALLOWED: dict[tuple[str, str], str] = {
    ("formation_env.env", "formation_env.viz.render"): "pygame is optional",
    ("formation_env.experiments.runner", "formation_env.viz.plots"): "matplotlib is optional",
    ("formation_env.experiments.runner", "formation_env.viz.animation"): "pygame is optional",
    ("formation_env.experiments.scan", "formation_env.viz.scan_plot"): "matplotlib is optional",
    (
        "formation_env.experiments.benchmark.report",
        "formation_env.viz.benchmark_plot",
    ): "matplotlib is optional",
    ("formation_env.experiments.benchmark.report", "formation_env.viz.figure_io"): "matplotlib is optional",
    ("baselines.learned.rllib_backend", "formation_env.integrations.rllib"): "ray is optional",
    ("baselines.learned.rllib_backend", "baselines.learned.rllib_env"): "ray is optional (its env class)",
    ("baselines.learned.cli", "baselines.learned.sb3_backend"): "stable-baselines3 is optional (rllib)",
    (
        "baselines.learned.algorithms",
        "baselines.learned.extractors",
    ): "stable-baselines3 is optional (config checks, rllib)",
    (
        "baselines.learned.algorithms",
        "baselines.learned.central_critic",
    ): "stable-baselines3 is optional (config checks, rllib)",
    ("baselines.learned.cli", "baselines.learned.rllib_backend"): "ray is optional",
    ("formation_env.cli", "formation_env.integrations.ray_sweep"): "ray is optional",
}

#: Third-party packages only ``integrations`` and ``baselines`` may import.
ML_STACK = ("torch", "ray", "stable_baselines3", "tensorboard")


@dataclass(frozen=True)
class Import:
    """One import statement's target, as a dotted module name."""

    importer: str
    target: str
    line: int
    lazy: bool  #: inside a function body


def module_name(path: Path, root: Path = ROOT) -> str:
    """``formation_env/sim/world.py`` -> ``formation_env.sim.world`` (``__init__`` dropped)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> str:
    """The layer a project module belongs to (see :data:`ALLOWED`)."""
    parts = module.split(".")
    if parts[0] == "baselines":
        return "baselines"
    if len(parts) == 1 or parts[1] == "__main__":
        return "root"
    return parts[1]


def _baselines_part(module: str) -> str:
    """``baselines.thesis.controller`` -> ``thesis``; the package itself -> ``root``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "root"


def imports_of(source: str, importer: str, is_package: bool = False) -> list[Import]:
    """Every import in ``source`` (the module ``importer``), relative ones resolved."""
    tree = ast.parse(source)
    found: list[Import] = []

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = lazy or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend(Import(importer, a.name, child.lineno, lazy) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    package = importer.split(".")
                    package = package if is_package else package[:-1]
                    anchor = package[: len(package) - (child.level - 1)]
                    base = ".".join([*anchor, base] if base else anchor)
                found.append(Import(importer, base, child.lineno, lazy))
                # ``from pkg import module`` imports a module too
                found.extend(Import(importer, f"{base}.{a.name}", child.lineno, lazy) for a in child.names)
            visit(child, inner)

    visit(tree, False)
    return found


def project_modules() -> dict[str, Path]:
    """Every module of the packages under test, by dotted name."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if "_configs" not in path.parts:
                modules[module_name(path)] = path
    return modules


def project_imports() -> list[Import]:
    """Imports of project modules by project modules (unknown names, e.g. ``from x import
    function``, are mapped to the module that defines them)."""
    modules = project_modules()
    out = []
    for name, path in modules.items():
        for imp in imports_of(path.read_text(encoding="utf-8"), name, path.name == "__init__.py"):
            target = imp.target
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                out.append(Import(imp.importer, target, imp.line, imp.lazy))
    return sorted(set(out), key=lambda i: (i.importer, i.line, i.target))


def layering_violations(imports: list[Import]) -> list[str]:
    """Imports that run against :data:`ALLOWED` or are lazy without a listed reason."""
    problems = []
    for imp in imports:
        src, dst = layer_of(imp.importer), layer_of(imp.target)
        where = f"{imp.importer}:{imp.line} imports {imp.target}"
        if src != dst and dst not in ALLOWED[src]:
            problems.append(f"{where}: layer {src!r} may not import layer {dst!r}")
        if imp.lazy and (imp.importer, imp.target) not in LAZY_ALLOWED:
            problems.append(f"{where} inside a function (only optional dependencies may be imported lazily)")
        if imp.target.startswith("baselines") and not imp.importer.startswith("baselines"):
            problems.append(f"{where}: formation_env never imports baselines")
        if src == dst == "baselines":
            part, other = _baselines_part(imp.importer), _baselines_part(imp.target)
            if part in BASELINES_ALLOWED and other != part and other not in BASELINES_ALLOWED[part]:
                problems.append(f"{where}: baselines.{part} may not import baselines.{other}")
    return problems


def cycles(imports: list[Import]) -> list[list[str]]:
    """Strongly connected groups of more than one module (import cycles), lazy imports included."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        graph.setdefault(imp.importer, set()).add(imp.target)
        graph.setdefault(imp.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return groups


# --------------------------------------------------------------------------- the checks


def test_every_module_has_a_layer() -> None:
    unknown = {layer_of(m) for m in project_modules()} - set(ALLOWED)
    assert not unknown, f"modules outside every layer: {sorted(unknown)} (add them to ALLOWED)"


def test_imports_follow_the_layers() -> None:
    problems = layering_violations(project_imports())
    assert not problems, "\n".join(problems)


def test_no_import_cycles() -> None:
    groups = cycles(project_imports())
    assert not groups, f"import cycles: {groups}"


def test_core_imports_no_ml_stack_statically() -> None:
    problems = []
    for name, path in project_modules().items():
        if name.startswith("baselines") or layer_of(name) == "integrations":
            continue
        for imp in imports_of(path.read_text(encoding="utf-8"), name, path.name == "__init__.py"):
            if imp.target.split(".")[0] in ML_STACK:
                problems.append(f"{name}:{imp.line} imports {imp.target}")
    assert not problems, "\n".join(problems)


def test_importing_the_package_loads_no_ml_stack_and_no_baselines() -> None:
    probe = textwrap.dedent(
        """
        import sys
        import formation_env, formation_env.config, formation_env.env, formation_env.experiments.runner
        try:
            import formation_env.wrappers
        except ModuleNotFoundError:
            pass
        env = formation_env.parallel_env("thesis/basic_4")
        env.reset(seed=0)
        bad = sorted(m for m in sys.modules if m.split(".")[0] in {"torch", "ray", "stable_baselines3", "baselines"})
        print(",".join(bad))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert result.stdout.strip() == "", f"import formation_env loaded: {result.stdout.strip()}"


# --------------------------------------------------------------------------- the checker itself


def test_checker_catches_a_reversed_import() -> None:
    # sim is the bottom layer: importing the env from it must be reported.
    reversed_import = imports_of(
        "from formation_env.env import FormationParallelEnv\n", "formation_env.sim.x"
    )
    problems = layering_violations(
        [Import(i.importer, "formation_env.env", i.line, i.lazy) for i in reversed_import[:1]]
    )
    assert len(problems) == 1 and "layer 'sim' may not import layer 'env'" in problems[0]


def test_checker_catches_a_lazy_import_that_dodges_a_cycle() -> None:
    source = "def f():\n    from formation_env.sim.world import World\n    return World\n"
    found = imports_of(source, "formation_env.config.loader")
    problems = layering_violations(
        [Import(i.importer, "formation_env.sim.world", i.line, i.lazy) for i in found[:1]]
    )
    assert len(problems) == 1 and "inside a function" in problems[0]


def test_checker_keeps_the_policy_protocol_below_the_controllers() -> None:
    found = imports_of("from baselines.thesis.controller import ThesisController\n", "baselines.base")
    problems = layering_violations(
        [Import("baselines.base", "baselines.thesis.controller", found[0].line, False)]
    )
    assert problems == [
        "baselines.base:1 imports baselines.thesis.controller: baselines.base may not import baselines.thesis"
    ]


def test_checker_finds_cycles_and_resolves_relative_imports() -> None:
    edges = [Import("a", "b", 1, False), Import("b", "c", 1, False), Import("c", "a", 1, True)]
    assert cycles(edges) == [["a", "b", "c"]]
    assert cycles(edges[:2]) == []
    found = imports_of("from .world import World\nfrom . import lattice\n", "formation_env.sim.graph")
    assert {i.target for i in found} >= {"formation_env.sim.world", "formation_env.sim.lattice"}


@pytest.mark.parametrize(
    ("module", "layer"),
    [
        ("formation_env", "root"),
        ("formation_env.__main__", "root"),
        ("formation_env.env", "env"),
        ("formation_env.sim.world", "sim"),
        ("baselines.thesis.controller", "baselines"),
    ],
)
def test_layer_of(module: str, layer: str) -> None:
    assert layer_of(module) == layer
