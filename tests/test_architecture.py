"""The layout: no import cycle anywhere, layers one way, no generated output under version control.

``lint-imports`` (contracts in pyproject.toml) is the CI step that enforces the layers; these tests keep
the same promises checkable with nothing but the standard library, and they scan every import statement,
those inside functions included (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dreps_gym", "envs", "trainers")
#: The one upward reach: ``python -m dreps_gym`` is the command line, which lives at the top.
ALLOWED_UPWARD = {("dreps_gym.__main__", "trainers.cli")}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))}


def _imported(node: ast.AST, module: str, is_package: bool, known: set[str]) -> Iterator[str]:
    """The project modules an import statement loads (``from pkg import sub`` loads ``pkg.sub``)."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
        return
    if not isinstance(node, ast.ImportFrom):
        return
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - node.level + 1]
        source = ".".join([*base, node.module] if node.module else base)
    else:
        source = node.module or ""
    for alias in node.names:
        candidate = f"{source}.{alias.name}"
        yield candidate if candidate in known else source


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (anywhere in its body)."""
    modules = _modules()
    known = set(modules)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        targets = set()
        for node in ast.walk(tree):
            for target in _imported(node, name, path.name == "__init__.py", known):
                while target and target not in known:  # ``import a.b.c`` of a module: its nearest module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    targets.add(target)
        graph[name] = targets
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm: the components with more than one module are the import cycles."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph.get(node, ())):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [c for c in components if len(c) > 1]


def test_no_import_cycle() -> None:
    # a package's __init__ importing its own children is no cycle unless a child imports it back
    cycles = strongly_connected(import_graph())
    assert not cycles, f"import cycles: {cycles}"


def test_scanner_finds_a_cycle() -> None:
    """The scan itself can fail: a two-module loop and a self-contained chain."""
    graph = {"a": {"b"}, "b": {"a", "c"}, "c": set(), "d": {"c"}}
    assert strongly_connected(graph) == [["a", "b"]]
    assert strongly_connected({"x": {"y"}, "y": set()}) == []


LAYERS = [
    ("dreps_gym",),
    ("envs",),
    ("trainers.strategies",),
    (
        "trainers.trainer", "trainers.state", "trainers.persistence", "trainers.rollouts",
        "trainers.arguments", "trainers.callbacks", "trainers.save_util", "trainers.untrusted", "trainers",
    ),
    ("trainers.experiments",),
    ("trainers.cli",),
]  # fmt: skip


def _layer(module: str) -> int:
    """The layer of a module: the one whose longest prefix matches (``trainers`` is the package itself)."""
    best, length = -1, -1
    for level, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > length:
                best, length = level, len(prefix)
    return best


def test_imports_run_one_way() -> None:
    upward = [
        (module, target)
        for module, targets in import_graph().items()
        for target in targets
        if _layer(target) > _layer(module) and (module, target) not in ALLOWED_UPWARD
    ]
    assert not upward, f"imports reaching up a layer: {upward}"


def test_every_module_is_in_a_layer() -> None:
    assert [m for m in import_graph() if _layer(m) < 0] == []


def test_no_generated_output_is_tracked() -> None:
    """Benchmark scratch output, COCO data folders, caches and TensorBoard events stay out of git."""
    try:
        files = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.splitlines()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    generated = [
        f for f in files
        if f.startswith(("runs/", "runs_tmp/", "site/", "build/", "dist/"))
        or "/exdata/" in f or f.startswith("exdata/") or "__pycache__" in f
        or ".egg-info" in f or "events.out.tfevents" in f
    ]  # fmt: skip
    assert generated == []


def test_readme_layout_matches_the_tree() -> None:
    """Every package folder README's Layout block names exists, and every top-level package is named."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Layout", 1)[1].split("```", 2)[1]
    named = {line.split()[0].rstrip("/") for line in block.splitlines() if line and not line.startswith(" ")}
    for folder in named:
        assert (ROOT / folder).exists(), f"README's Layout names {folder}/, which does not exist"
    packages = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert packages <= named, f"packages missing from README's Layout: {sorted(packages - named)}"
    subpackages = {str(p.parent.relative_to(ROOT)) for p in ROOT.glob("trainers/*/__init__.py")} | {
        str(p.parent.relative_to(ROOT)) for p in ROOT.glob("trainers/*/*/__init__.py")
    }
    for sub in subpackages:
        assert sub.split("/", 1)[1] + "/" in block, f"README's Layout does not describe {sub}/"


#: A repository path a config or a page names: a folder of the tree, then a file with an extension.
_NAMED_PATH = re.compile(
    r"(?<![\w/.-])((?:dreps_gym|envs|trainers|benchmarks|tests|configs|docs)/[\w/.-]*\w\.(?:py|ya?ml|md|png|gif|csv))"
)
#: Names the pages use as placeholders, not as files of the tree.
_PLACEHOLDERS = {"configs/x.yaml", "docs/results/gym/zoo/ENV/curves.csv"}


def named_paths(text: str) -> set[str]:
    """The repository paths a text names (``trainers/experiments/baselines.py``, ``configs/x.yaml``)."""
    return {m.group(1) for m in _NAMED_PATH.finditer(text)} - _PLACEHOLDERS


def test_the_path_scanner_reads_config_comments() -> None:
    comment = "ppo: {}  # see trainers/baselines.py for their settings (docs/cli.md)"
    assert named_paths(comment) == {"trainers/baselines.py", "docs/cli.md"}


def test_every_path_configs_and_pages_name_exists() -> None:
    """A file moves, its mentions follow: every path a config comment, README or a docs page names is in the
    tree (a docs page may name it relative to docs/)."""
    configs = sorted((ROOT / "configs").rglob("*.y*ml"))
    sources = [*configs, ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    missing = []
    for source in sources:
        bases = [ROOT, ROOT / "docs"] if source.parent.name == "docs" else [ROOT]
        for path in named_paths(source.read_text(encoding="utf-8")):
            if not any((base / path).exists() for base in bases):
                missing.append(f"{source.relative_to(ROOT)}: {path}")
    assert missing == []
