"""``dreps-gym docs``: README's and the docs' measured figures, copied from the files that hold them.

A measured figure (a time, a reward, a success count, an ERT, a ratio) is written by the command that
measures it, into a Markdown file under ``docs/results/``; a page shows it only inside a *results block*
whose content is that file, verbatim::

    <!-- results: docs/results/compare/multimodal2d/headline.md -->
    ...the file's text...
    <!-- /results -->

``dreps-gym docs`` rewrites every block of README.md and docs/*.md from its file; ``--check`` changes
nothing and fails (exit 1) when a block differs from its file, when a block has no command beside it (a
``python ...`` line earlier in the same section naming the file or its folder), when README's prose
outside the blocks states a run time, a success count or a speed ratio, or when a table row of docs/*.md
outside the blocks does (or states an ERT). A re-run that changes a number therefore fails the tests until
the pages are regenerated, and neither prose nor a hand-typed table can keep a stale figure. Figures of
past experiments that no current command reproduces live under ``docs/results/records/``.

Standard library only: it runs without any extra, and the tests import it directly.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RESULTS_DIR = "docs/results/"
_OPEN = re.compile(r"^<!--\s*results:\s*(?P<path>\S+)\s*-->[ \t]*$", re.MULTILINE)
_CLOSE = re.compile(r"^<!--\s*/results\s*-->[ \t]*$", re.MULTILINE)
_HEADING = re.compile(r"^#{1,6} ", re.MULTILINE)
_FENCE = re.compile(r"^```.*?^```[ \t]*$", re.MULTILINE | re.DOTALL)
#: A command with its ``\``-continued lines (the continuation is taken as a unit before any character).
_COMMAND = re.compile(r"python (?:-m dreps_gym|benchmarks/)(?:\\\n|[^\n])*")
#: Measured figures that may only appear inside a results block: durations ("~15 s", "4 min 47 s",
#: "42 min of CPU"; a bound such as "≤ 2 ms" or a definition "T = 20 s" is not a measurement), success
#: counts ("48/50") and speed ratios ("2.08×"; a factor in a definition, "0.6 × the cost", is spaced).
_FIGURES = (
    re.compile(r"(?<![≤≥<>=\d.,])(?<![≤≥<>=] )\b\d[\d,.]*\s?(?:ms|s|min|h|seconds?|minutes?|hours?)\b"),
    re.compile(r"(?<![\w/.])\d+/\d+(?![\w/.])"),
    re.compile(r"\b\d+(?:\.\d+)?×"),
)
#: The measured figures a Markdown table row of docs/*.md may only state inside a results block: a cell
#: that is a duration ("4 min 47 s", "1.2 ms", "1.50 / 1.42 ms"; a bound "≤ 10 min", a formula "0.5 h / …"
#: or a duration inside a definition, "a multiple of 10 ms", is not), a success count n/m over more than
#: one run ("19/20"; "0/1" is a definition), a speed ratio ("1.44×") and an ERT in the harness's notation
#: ("1.18e+04"). A citation's table (a paper's published figures) states none of them.
_CELL_DURATION = re.compile(
    r"^\s*(?:\*\*)?[~≈]?\d[\d,.]*(?:\s?/\s?\d[\d,.]*)*\s?(?:ms|s|min|h|seconds?|minutes?|hours?)\b(?!\s*/)"
)
_COUNT = re.compile(r"(?<![\w/.])(\d+)/(\d+)(?![\w/.])")
_ERT = re.compile(r"(?<![\w.])\d(?:\.\d+)?e[+-]\d\d\b")
_PAGES = ("README.md", "docs/*.md")


@dataclass(frozen=True)
class Block:
    """One results block: the file it shows, and where its content lies in the page's text."""

    path: str
    body: str
    start: int  # offset of the content (after the opening marker's line)
    end: int  # offset of the closing marker
    line: int  # line number of the opening marker


def blocks(text: str, page: str = "page") -> list[Block]:
    """The results blocks of a page, in order; an unclosed or nested block is a ``ValueError``."""
    found = []
    for opening in _OPEN.finditer(text):
        start = opening.end() + 1
        closing = _CLOSE.search(text, start - 1)
        line = text.count("\n", 0, opening.start()) + 1
        if closing is None:
            raise ValueError(f"{page}:{line}: results block of {opening['path']} is not closed")
        nested = _OPEN.search(text, start, closing.start())
        if nested is not None:
            raise ValueError(f"{page}:{line}: results block of {opening['path']} is not closed")
        found.append(Block(opening["path"], text[start : closing.start()], start, closing.start(), line))
    if len(_CLOSE.findall(text)) != len(found):
        raise ValueError(f"{page}: a '<!-- /results -->' closes no block")
    return found


def fragment(root: Path, path: str, page: str = "page") -> str:
    """The text a block of ``path`` must hold: the file under ``root``, ending in one newline."""
    if not path.startswith(RESULTS_DIR) or ".." in Path(path).parts:
        raise ValueError(f"{page}: results block {path}: blocks show files under {RESULTS_DIR} only")
    file = root / path
    if not file.is_file():
        raise ValueError(f"{page}: results block {path}: no such file (run the command beside it)")
    text = file.read_text(encoding="utf-8").strip("\n")
    if _OPEN.search(text) or _CLOSE.search(text):
        raise ValueError(f"{page}: results block {path}: a results file cannot hold results markers")
    return f"{text}\n" if text else ""


def render(text: str, root: Path, page: str = "page") -> str:
    """The page with every results block replaced by its file."""
    out, last = [], 0
    for block in blocks(text, page):
        out += [text[last : block.start], fragment(root, block.path, page)]
        last = block.end
    return "".join([*out, text[last:]])


def stale(text: str, root: Path, page: str = "page") -> list[str]:
    """One message per block whose content differs from its file."""
    return [
        f"{page}:{b.line}: the block of {b.path} differs from the file (run: python -m dreps_gym docs)"
        for b in blocks(text, page)
        if b.body != fragment(root, b.path, page)
    ]


def commandless(text: str, page: str = "page") -> list[str]:
    """One message per block with no command beside it: a ``python -m dreps_gym ...`` or ``python
    benchmarks/...`` line between the section's heading and the block, naming the file or its folder."""
    messages, found = [], blocks(text, page)
    inside = [(b.start, b.end) for b in found]  # a block's own headings (a file's tables) start no section
    headings = [m.start() for m in _HEADING.finditer(text) if not any(a <= m.start() < z for a, z in inside)]
    for block in found:
        heading = max((h for h in headings if h < block.start), default=0)
        commands = [c.replace("\\\n", " ") for c in _COMMAND.findall(text, heading, block.start)]
        folder = str(Path(block.path).parent)
        if not any(block.path in c or re.search(rf"{re.escape(folder)}(?![\w.-])", c) for c in commands):
            messages.append(
                f"{page}:{block.line}: no command beside the block of {block.path} "
                "(a python line in the same section writing it, naming the file or its folder)"
            )
    return messages


def prose(text: str) -> Iterator[tuple[int, str]]:
    """(line number, line) of the text outside results blocks and code, code comments included (a
    ``# ~15 s`` after a command is prose too)."""
    kept = list(text)
    for start, end in [(b.start, b.end) for b in blocks(text)]:
        kept[start:end] = _blank(text[start:end])
    for fence in _FENCE.finditer(text):
        start = fence.start()
        for line in fence.group(0).splitlines(keepends=True):
            comment = line.find(" # ") if not line.startswith("#") else 0
            cut = len(line) if comment < 0 else comment
            kept[start : start + cut] = _blank(line[:cut])
            start += len(line)
    for number, line in enumerate("".join(kept).splitlines(), start=1):
        yield number, re.sub(r"`[^`]*`", " ", line)


def _blank(text: str) -> list[str]:
    return [c if c == "\n" else " " for c in text]


def figures_in_prose(text: str, page: str = "page") -> list[str]:
    """One message per measured figure stated outside the results blocks."""
    return [
        f"{page}:{number}: {match.group(0)!r} is a measured figure outside a results block"
        for number, line in prose(text)
        for pattern in _FIGURES
        for match in pattern.finditer(line)
    ]


def figures_in_tables(text: str, page: str = "page") -> list[str]:
    """One message per Markdown table row outside the results blocks that states a measured figure."""
    messages = []
    for number, line in prose(text):
        if not line.lstrip().startswith("|"):
            continue
        cells = line.strip().strip("|").split("|")
        found = [m.group(0) for m in map(_CELL_DURATION.search, cells) if m]
        found += [m.group(0) for m in _COUNT.finditer(line) if int(m[1]) <= int(m[2]) and int(m[2]) > 1]
        found += [m.group(0) for pattern in (_FIGURES[2], _ERT) for m in pattern.finditer(line)]
        if found:
            messages.append(
                f"{page}:{number}: the table row states {', '.join(repr(f.strip()) for f in found)}, a "
                "measured figure outside a results block (move the table into a docs/results/ file)"
            )
    return messages


def problems(root: Path, pages: Sequence[Path] | None = None) -> list[str]:
    """Everything ``docs --check`` reports for the pages (default README.md and docs/*.md)."""
    messages = []
    for page in pages if pages is not None else default_pages(root):
        name = str(page.relative_to(root)) if page.is_relative_to(root) else str(page)
        text = page.read_text(encoding="utf-8")
        messages += stale(text, root, name) + commandless(text, name)
        messages += (
            figures_in_prose(text, name) if page.name == "README.md" else figures_in_tables(text, name)
        )
    return messages


def default_pages(root: Path) -> list[Path]:
    return [path for pattern in _PAGES for path in sorted(root.glob(pattern)) if path.is_file()]


def add_arguments(parser: Any) -> None:
    """Arguments of ``dreps-gym docs``."""
    parser.description = (
        "Copy every results file (docs/results/...) into the results blocks of README.md and docs/*.md "
        "that show it; --check changes nothing and fails if a block is stale, has no command beside it, "
        "or README's prose or a table row of docs/*.md states a measured figure outside a block."
    )
    parser.add_argument("pages", nargs="*", type=Path, help="pages to update (default: README.md docs/*.md)")
    parser.add_argument("--root", type=Path, default=Path("."), help="the repository (default: .)")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if anything is stale")


def run(args: Any) -> int:
    """``dreps-gym docs``: regenerate (or, with ``--check``, verify) the results blocks."""
    root = Path(args.root).resolve()
    pages = [Path(p).resolve() for p in args.pages] or default_pages(root)
    if args.check:
        messages = problems(root, pages)
        for message in messages:
            print(message, file=sys.stderr)
        print(f"{len(pages)} pages checked: {'stale' if messages else 'up to date'}")
        return 1 if messages else 0
    changed = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        new = render(text, root, page.name)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page.name)
    print(f"updated {', '.join(changed)}" if changed else "every results block is up to date")
    return 0
