"""README cannot rot: its Python blocks and its ``python -m dreps_gym`` commands run here, shrunk to tiny
budgets, the way pycma and COCO execute their docstring examples.

A block preceded by ``<!-- readme-test: skip (reason) -->`` is left out; everything else runs, new blocks
included. Shrinking: Python blocks get ``total_timesteps`` of one batch and loops of two turns; commands get
``--quick --seeds 1 --jobs 1`` (compare), ``--total-timesteps 1`` (train: one batch), and a compare naming no
strategy runs REPS and DREPS only. Everything runs in one temporary folder, in README order, as a user
following it would (so a ``plot`` of an earlier ``compare`` folder works).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SKIP = re.compile(r"<!--\s*readme-test:\s*skip\b")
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
    from trainers.cli import main

    blocks = readme_blocks(README.read_text(encoding="utf-8"))
    python = [shrink_python(code) for language, code in blocks if language == "python"]
    commands = [
        shrink_command(c)
        for language, code in blocks
        if language in ("bash", "sh")
        for c in cli_commands(code)
    ]
    assert python and commands, "README lost its examples"
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "readme"}
    for code in python:  # one namespace: later blocks use the names of earlier ones, as in a session
        exec(compile(code, str(README), "exec"), namespace)  # the README's own examples
    for args in commands:
        if "ray" in args and "--backend" in args and importlib.util.find_spec("ray") is None:
            continue  # the ray extra is not installed here
        with contextlib.redirect_stdout(io.StringIO()):
            code = _exit_code(main, args)
        assert code == 0, f"python -m dreps_gym {shlex.join(args)} exited with {code}"


def _exit_code(main: object, args: list[str]) -> int:
    try:
        return int(main(args))  # type: ignore[operator]
    except SystemExit as stop:  # --help and --version exit through argparse
        return int(stop.code or 0)
