"""CI's own rules: a skipped test of an installed extra fails in CI; the docs site and the project's files."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

TEST_FILE = """
import sys
import pytest

sys.modules["cma"] = None  # an extra's module that cannot be imported, like cocopp without six
pytest.importorskip("cma")

def test_needs_pycma():
    pass
"""
INNER_SKIP = """
import pytest

def test_needs_cocopp():
    pytest.importorskip("cocopp_missing_dependency_six_is_absent")

def test_skipped_for_another_reason():
    pytest.skip("not a git checkout")
"""


def test_a_skip_for_an_installed_extra_fails_in_ci(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytester.makepyfile(test_extra=TEST_FILE)
    monkeypatch.setenv("CI", "true")
    pytester.runpytest("-p", "ci_skips").assert_outcomes(errors=1)
    monkeypatch.setenv("CI", "false")
    pytester.runpytest("-p", "ci_skips").assert_outcomes(skipped=1)


def test_other_skips_stay_skips_in_ci(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    pytester.makepyfile(test_inner=INNER_SKIP)
    monkeypatch.setenv("CI", "true")
    pytester.runpytest("-p", "ci_skips").assert_outcomes(skipped=2)


# ---------------------------------------------------------------------------------- the project's files
ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict[str, Any]:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_cocopp_dependencies_are_declared_in_the_coco_extra() -> None:
    """cocopp imports six without declaring it: a fresh ``.[coco]`` install must still run cocopp."""
    coco = _pyproject()["project"]["optional-dependencies"]["coco"]
    assert any(re.match(r"six\b", requirement) for requirement in coco)


def test_license_changelog_and_type_markers() -> None:
    project = _pyproject()
    assert project["project"]["license"] == {"text": "MIT"}
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    version = project["project"]["version"]
    assert "## Unreleased" in changelog and re.search(
        rf"^## {re.escape(version)} - \d{{4}}-\d\d-\d\d$", changelog, re.M
    )
    package_data = project["tool"]["setuptools"]["package-data"]
    for package in ("dreps_gym", "envs", "trainers"):
        assert (ROOT / package / "py.typed").is_file() and "py.typed" in package_data[package]
    assert any(r.startswith("mypy") for r in project["project"]["optional-dependencies"]["test"])
    assert project["tool"]["mypy"]["files"] == ["dreps_gym"]


def test_ci_runs_the_type_checker_the_docs_site_and_the_core_only_install() -> None:
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    for step in ("lint-imports", "mypy", "mkdocs build --strict", ".ci/core_only.sh", "python -m pytest"):
        assert step in script, step


def test_every_docs_page_is_in_the_site() -> None:
    """mkdocs.yml's nav lists every page of docs/ (the results files are linked, not navigated)."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    pages = {p for p in pages if not p.startswith("results/")}
    assert pages, "no docs pages"
    missing = sorted(p for p in pages if f": {p}" not in nav)
    assert not missing, f"pages missing from mkdocs.yml's nav: {missing}"
    assert not (ROOT / "docs" / "index.md").exists(), "the home page is README.md (mkdocs_hooks.py)"


def test_the_site_home_page_is_readme_with_its_links_made_relative() -> None:
    import mkdocs_hooks

    page = mkdocs_hooks.readme_as_index("see [the trainer](docs/trainer.md) and [x](https://a/docs/b)")
    assert page == "see [the trainer](trainer.md) and [x](https://a/docs/b)"


def test_the_project_speaks_for_itself() -> None:
    """No file cites a specification or tracker the user does not have: the docs are the reference."""
    outside = "shared" + "/paper"  # spelt apart, so that this file does not match itself
    pattern = re.compile(rf"DESIGN ?§|DESIGN\.md|{outside}|\bissues? ?#?\d+|§ ?\d", re.IGNORECASE)
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=False)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    offenders = []
    for name in files.stdout.splitlines():
        path = ROOT / name
        if path.suffix not in {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ""} or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        offenders += [f"{name}: {m.group(0)!r}" for m in pattern.finditer(text)]
    assert not offenders, offenders


def test_a_core_only_install_names_each_missing_extra() -> None:
    """``.ci/core_only.py`` with the extras hidden: the core works; trainer, cmaes, lra-cma and the WAM
    tasks each raise one ImportError naming their extra (CI runs the same script in a real core-only
    venv)."""
    result = subprocess.run(
        [sys.executable, str(ROOT / ".ci" / "core_only.py"), "--simulate"],
        capture_output=True, text=True, check=False, cwd=ROOT,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count("ok ") == 6


def test_the_theory_is_written_down_in_the_docs() -> None:
    """The mathematics the code cites (``docs/theory.md``): duals, gradient, Hessian, clusters, guard."""
    theory = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    for heading in ("## REPS", "## Reuse", "## DREPS", "## Clustering", "## The KL guard"):
        assert f"\n{heading}" in theory, heading
    for term in ("**Gradient.**", "**Hessian.**", "π must stay normalisable", "Reduction to REPS"):
        assert term in theory, term
    cited = subprocess.run(["git", "grep", "-l", "docs/theory.md"], cwd=ROOT, capture_output=True, text=True)
    assert "dreps_gym/dreps.py" in cited.stdout or cited.returncode != 0
