"""README and the docs pages cannot rot: their Python blocks and their ``python -m dreps_gym`` commands run
here, shrunk to tiny budgets, the way pycma and COCO execute their docstring examples.

A block preceded by ``<!-- readme-test: skip (reason) -->`` is left out; everything else runs, new blocks
included. Shrinking: Python blocks get ``total_timesteps`` of one batch and loops of two turns; commands get
``--quick --seeds 1 --jobs 1`` (compare), ``--total-timesteps 1`` (train: one batch), ``--quick --jobs 1``
(bench: one seed, one problem per group, a few updates), and a compare naming no strategy runs REPS and
DREPS only. The ``python benchmarks/...`` scripts the pages name (in blocks or inline) are timings, never
shrinkable to a test: each must exist and parse its options (``--help``). Each page runs in a temporary
folder of its own, in the page's order, as a user following it would (so a ``plot`` of an earlier
``compare`` folder works), its Python blocks in one namespace. Only install lines may be skipped
(``<!-- readme-test: skip (install) -->``). ``replay`` films get 5 frames of 40x30.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from trainers.experiments import results_blocks

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The docs pages whose examples run too (the results files under docs/results/ hold no examples).
DOCS_PAGES = sorted((ROOT / "docs").glob("*.md"))
#: A skip marker is a line of its own (a page may name the marker in its prose without skipping anything).
SKIP = re.compile(r"^\s*<!--\s*readme-test:\s*skip\b.*-->\s*$")
FENCE = re.compile(r"^```(\w*)\s*$")
TWO_STRATEGIES = ["--strategy", "reps", "--strategy", "dreps"]


def readme_blocks(text: str) -> list[tuple[str, str]]:
    """``(language, code)`` of every fenced block not marked to skip."""
    blocks: list[tuple[str, str]] = []
    lines = text.splitlines()
    index = 0
    while index < len(lines):
        match = FENCE.match(lines[index])
        if not match:
            index += 1
            continue
        end = next(k for k in range(index + 1, len(lines)) if lines[k].startswith("```"))
        previous = next((lines[k] for k in range(index - 1, -1, -1) if lines[k].strip()), "")
        if not SKIP.search(previous):
            blocks.append((match.group(1), "\n".join(lines[index + 1 : end])))
        index = end + 1
    return blocks


def shrink_python(code: str) -> str:
    code = re.sub(r"total_timesteps=[^,)\n]+", "total_timesteps=1", code)
    code = re.sub(r"\.learn\((?!total_timesteps)[^,)\n]+", ".learn(1", code)
    return re.sub(r"range\(\d+\)", "range(2)", code)


def cli_commands(code: str) -> list[list[str]]:
    """The ``python -m dreps_gym ...`` lines of a bash block (continuations joined, comments cut)."""
    joined = re.sub(r"\\\n\s*", " ", code)
    commands = []
    for line in joined.splitlines():
        words = shlex.split(line, comments=True)
        if words[:3] == ["python", "-m", "dreps_gym"]:
            commands.append(words[3:])
    return commands


def shrink_command(args: list[str]) -> list[str]:
    args = list(args)
    if args[:1] == ["compare"]:
        args = [
            *_drop_option(_drop_option(args, "--seeds"), "--jobs"),
            "--quick",
            "--seeds",
            "1",
            "--jobs",
            "1",
        ]
        args.append("--no-progress")
        if "--strategy" not in args and "--with-sb3" not in args:
            args += TWO_STRATEGIES
    if args[:1] == ["train"]:
        args = [*_drop_option(args, "--total-timesteps"), "--total-timesteps", "1"]
    if args[:1] == ["bench"]:  # one seed, one problem per group, a few updates (bench --quick)
        args = [*_drop_option(_drop_option(args, "--seeds"), "--jobs"), "--quick", "--jobs", "1", "--quiet"]
    if args[:1] == ["replay"]:
        args = [*_drop_option(_drop_option(args, "--frames"), "--size"), "--frames", "5", "--size", "40x30"]
    return args


def _drop_option(args: list[str], option: str) -> list[str]:
    out, skip = [], False
    for word in args:
        if skip:
            skip = False
        elif word == option:
            skip = True
        elif not word.startswith(f"{option}="):
            out.append(word)
    return out


def test_the_extractor_honours_the_skip_marker() -> None:
    marker = "<!-- readme-test: skip (needs a GPU) -->"
    text = f"a\n```python\nx = 1\n```\n{marker}\n```bash\npython -m dreps_gym x\n```\n"
    assert readme_blocks(text) == [("python", "x = 1")]
    named = f"a page may mark a block with `{marker}`\n```python\ny = 2\n```\n"
    assert readme_blocks(named) == [("python", "y = 2")], "a marker named in prose skips nothing"
    shrunk = shrink_command(["compare", "c.yaml", "--seeds", "50"])
    assert shrunk == [
        "compare",
        "c.yaml",
        "--quick",
        "--seeds",
        "1",
        "--jobs",
        "1",
        "--no-progress",
        *TWO_STRATEGIES,
    ]
    assert cli_commands("python -m dreps_gym train c.yaml \\\n  --seed 0   # comment") == [
        ["train", "c.yaml", "--seed", "0"]
    ]


def test_readme_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    python, commands = page_examples(README)
    assert python and commands, "README lost its examples"
    run_examples(README, tmp_path, monkeypatch)


@pytest.mark.parametrize("page", DOCS_PAGES, ids=lambda page: page.name)
def test_docs_examples_run(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run_examples(page, tmp_path, monkeypatch)


def page_examples(page: Path) -> tuple[list[str], list[list[str]]]:
    """The page's Python blocks and ``python -m dreps_gym`` commands, shrunk."""
    blocks = readme_blocks(page.read_text(encoding="utf-8"))
    python = [shrink_python(code) for language, code in blocks if language == "python"]
    commands = [
        shrink_command(c)
        for language, code in blocks
        if language in ("bash", "sh")
        for c in cli_commands(code)
    ]
    return python, commands


def run_examples(page: Path, folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run a page's examples in ``folder``, Python blocks first, then its commands, in the page's order."""
    python, commands = page_examples(page)
    (folder / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(folder)
    try:
        _run(page, python, commands)
    finally:  # a page that started Ray leaves none behind: the next page sizes its own
        ray = sys.modules.get("ray")
        if ray is not None and ray.is_initialized():
            ray.shutdown()


def _run(page: Path, python: list[str], commands: list[list[str]]) -> None:
    from trainers.cli import main

    namespace: dict[str, object] = {"__name__": "readme"}
    for code in python:  # one namespace: later blocks use the names of earlier ones, as in a session
        exec(compile(code, str(page), "exec"), namespace)  # the page's own examples
    for args in commands:
        if "ray" in args and "--backend" in args and importlib.util.find_spec("ray") is None:
            continue  # the ray extra is not installed here
        with contextlib.redirect_stdout(io.StringIO()):
            code = _exit_code(main, args)
        assert code == 0, f"{page.name}: python -m dreps_gym {shlex.join(args)} exited with {code}"


def test_readme_benchmark_scripts_exist_and_take_their_options() -> None:
    text = "\n".join(page.read_text(encoding="utf-8") for page in [README, *DOCS_PAGES])
    scripts = sorted(set(re.findall(r"python (benchmarks/\w+\.py)", text)))
    assert scripts, "README and the docs name no benchmark script"
    for script in scripts:
        result = subprocess.run(
            [sys.executable, script, "--help"], cwd=ROOT, capture_output=True, text=True, check=False
        )
        assert result.returncode == 0, f"{script} --help: {result.stderr[-500:]}"


def _exit_code(main: object, args: list[str]) -> int:
    try:
        return int(main(args))  # type: ignore[operator]
    except SystemExit as stop:  # --help and --version exit through argparse
        return int(stop.code or 0)


# ------------------------------------------------------------------------------------- results blocks
def test_readme_and_docs_figures_are_the_results_files() -> None:
    """Every measured figure of README sits in a results block equal to its docs/results/ file, with the
    command that writes the file beside it; ``python -m dreps_gym docs`` regenerates the blocks."""
    assert results_blocks.blocks(README.read_text(encoding="utf-8")), "README shows no results file"
    assert results_blocks.problems(ROOT) == []


#: The measured figures each page shows, as results blocks of these files (each with its command beside it):
#: a figure quoted in a page's prose goes stale when its file is re-measured, a block cannot.
SHOWN = {
    "README.md": {"compare/multimodal2d/headline.md"},
    "docs/results.md": {
        "compare/multimodal2d/headline.md",
        "compare/bottles/headline.md",
        *(f"bench/{name}/headline.md" for name in ("robot", "highd", "largescale", "regression", "ablation")),
        "gym/benchmark.md",
    },
    "docs/benchmarks.md": {
        *("speed/core.md", "speed/trainer.md", "speed/wam.md", "gym/rollout_backends.md"),
        *("bench/paper/headline.md", "bench/wam/ert.md", "bench/bbob/headline.md"),
        *(f"records/{name}.md" for name in ("default_bench_cpu", "bench_times", "where_dreps_stands")),
    },
    "docs/gymnasium.md": {"gym/mountaincar/summary.md", "gym/swimmer/summary.md"},
    "docs/algorithm.md": {
        *(f"bench/{name}/ratios.md" for name in ("robot", "highd", "largescale", "regression")),
        *(
            f"records/first_round_{name}.md"
            for name in ("ablation_n50_ert", "n20_ert", "ratios_n50", "bottles")
        ),
        *(f"records/{name}.md" for name in ("targets_previous_default", "targets_first_round")),
        *(f"records/ipop_memory_target_{name}.md" for name in ("0.1", "1")),
    },
    "docs/guarantees.md": {"records/outlier_tell.md", "records/cost_of_checks.md"},
    "docs/trainer.md": {"records/trainer_overhead.md"},
    "docs/environments.md": {
        *(f"watch/{name}.md" for name in ("bottles", "circle", "swimmer")),
        "backends/summary.md",
    },
}


def test_each_page_shows_its_figures_as_results_blocks() -> None:
    for page, files in SHOWN.items():
        shown = {block.path for block in results_blocks.blocks((ROOT / page).read_text(encoding="utf-8"))}
        missing = {f"docs/results/{name}" for name in files} - shown
        assert not missing, f"{page} does not show {sorted(missing)} as results blocks"


def test_a_changed_results_file_fails_until_the_page_is_regenerated(tmp_path: Path) -> None:
    (tmp_path / "docs/results/x").mkdir(parents=True)
    result = tmp_path / "docs/results/x/headline.md"
    result.write_text("| a | 48/50 |\n", encoding="utf-8")
    page = tmp_path / "README.md"
    page.write_text(
        "# T\n\n```bash\npython -m dreps_gym compare c.yaml --out docs/results/x\n```\n\n"
        "<!-- results: docs/results/x/headline.md -->\n| a | 48/50 |\n<!-- /results -->\n",
        encoding="utf-8",
    )
    assert results_blocks.problems(tmp_path) == []
    result.write_text("| a | 47/50 |\n", encoding="utf-8")  # a re-run changed a number
    assert any("differs from the file" in m for m in results_blocks.problems(tmp_path))
    args = argparse.Namespace(root=tmp_path, pages=[], check=False)
    assert results_blocks.run(args) == 0
    assert "| a | 47/50 |" in page.read_text(encoding="utf-8")
    assert results_blocks.problems(tmp_path) == []


def test_a_block_needs_its_command_and_a_file_under_docs_results(tmp_path: Path) -> None:
    text = "# T\n\n<!-- results: docs/results/y.md -->\nold\n<!-- /results -->\n"
    (tmp_path / "docs/results").mkdir(parents=True)
    (tmp_path / "docs/results/y.md").write_text("old\n", encoding="utf-8")
    assert results_blocks.commandless(text) and not results_blocks.stale(text, tmp_path)
    beside = "# T\n`python benchmarks/bench_speed.py --out docs/results/y.md`\n" + text.split("\n", 1)[1]
    assert results_blocks.commandless(beside) == []
    elsewhere = "# T\n`python -m dreps_gym x --out docs/results/y.md`\n## U\n" + text.split("\n", 1)[1]
    assert results_blocks.commandless(elsewhere), "a command of another section is not beside the block"
    two = (
        "# T\n`python -m dreps_gym bench c.yaml --out docs/results/a` and `... --out docs/results/b`\n"
        "<!-- results: docs/results/a/h.md -->\n### target 1%\n<!-- /results -->\n"
        "<!-- results: docs/results/b/h.md -->\n<!-- /results -->\n"
    )
    two = two.replace("`... --out docs/results/b`", "`python -m dreps_gym bench d.yaml --out docs/results/b`")
    assert results_blocks.commandless(two) == [], "a heading inside a block starts no section"
    with pytest.raises(ValueError, match="under docs/results/ only"):
        results_blocks.fragment(tmp_path, "README.md")
    with pytest.raises(ValueError, match="no such file"):
        results_blocks.fragment(tmp_path, "docs/results/missing.md")
    with pytest.raises(ValueError, match="not closed"):
        results_blocks.blocks("<!-- results: docs/results/y.md -->\nx\n")


def test_prose_may_not_state_a_measured_figure() -> None:
    measured = [
        "compare runs in ~15 s on 2 cores",
        "42 min of CPU",
        "4 min 47 s",
        "DREPS solves 48/50",
        "at 2.08× the rate",
        "```bash\npython -m dreps_gym compare c.yaml   # ~15 s on 2 cores\n```",
    ]
    for text in measured:
        assert results_blocks.figures_in_prose(text), text
    definitions = [
        "a target of ≤ 2 ms",
        "a demonstration of T = 20 s",
        "within 5 % of the optimum, 0.6 × the demonstration's cost",
        "x = 1/(r + τ), (1/N) Σ, 10K/3, docs/results/",
        "`python -m dreps_gym x --seeds 50/2`",
        "10 seeds, 100 rollouts",
        "<!-- results: docs/results/x.md -->\n48/50 in 57 s\n<!-- /results -->\n",
    ]
    for text in definitions:
        assert results_blocks.figures_in_prose(text) == [], text


def test_a_hand_typed_measured_table_row_fails_and_the_same_row_in_a_block_passes(tmp_path: Path) -> None:
    """A table row of docs/*.md that states a measured figure goes stale when the run is repeated; in a
    results block it is the file's, and ``docs --check`` keeps it equal to it."""
    measured = [
        "| bench_paper | 4 min 47 s | 9.2 min |",
        "| reps-N10 | 77.6 (19/20) | ∞ (0/120) |",
        "| 2-D | **1.44×** pycma's ERT |",
        "| reps-N20 | 1.18e+04 |",
        "| DREPS update | 1.50 / 1.42 ms | 1.46 ms |",
    ]
    for row in measured:
        assert results_blocks.figures_in_tables(f"# T\n\n{row}\n", "docs/x.md"), row
    allowed = [
        "| update ≤ 2 ms at N = 50, D = 20 | target ≤ 10 min |",
        "| `motion_time` | in (0, 60] s and a multiple of 10 ms |",
        "| `init_std` | 0.5 h / (√(o + 1) · max(1, s)) |",
        "| `n_dims` | an integer ≥ 2 (0/1 → an error) |",
        "| Swimmer (325) | 100 | 1,450 |",
        "| strategy | 1% | 0.1% |",
    ]
    for row in allowed:
        assert results_blocks.figures_in_tables(f"# T\n\n{row}\n", "docs/x.md") == [], row
    table = "| a | b |\n|---|---|\n| reps | 48/50 |\n"
    (tmp_path / "docs/results/records").mkdir(parents=True)
    (tmp_path / "docs/results/records/r.md").write_text(table, encoding="utf-8")
    head = "# T\n\nRun with `python -m dreps_gym compare c.yaml`, kept in docs/results/records/r.md:\n\n"
    page = tmp_path / "docs/page.md"
    page.write_text(head + table, encoding="utf-8")
    assert results_blocks.problems(tmp_path, [page]) == [
        "docs/page.md:7: the table row states '48/50', a measured figure outside a results block "
        "(move the table into a docs/results/ file)"
    ]
    page.write_text(
        f"{head}<!-- results: docs/results/records/r.md -->\n{table}<!-- /results -->\n", encoding="utf-8"
    )
    assert results_blocks.problems(tmp_path, [page]) == []


@pytest.mark.parametrize("page", [README, *DOCS_PAGES], ids=lambda page: page.name)
def test_only_install_lines_are_skipped(page: Path) -> None:
    """Every block of README and the docs runs in the tests but install lines (they change the
    environment)."""
    lines = page.read_text(encoding="utf-8").splitlines()
    for index, line in enumerate(lines):
        if SKIP.search(line):
            end = next(k for k in range(index + 2, len(lines)) if lines[k].startswith("```"))
            code = [c for c in lines[index + 2 : end] if c.strip() and not c.lstrip().startswith("#")]
            assert all(c.lstrip().startswith("pip ") for c in code), f"{page.name}:{index + 1} skips {code}"
