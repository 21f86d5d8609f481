"""MkDocs hooks (``mkdocs.yml``): README.md is the site's home page, so it is written once.

README links to ``docs/<page>``, the site serves the same page at ``<page>``: the links are rewritten,
nothing else. Links README makes to files outside docs/ (configs, tests) point at the repository.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

README = Path(__file__).with_name("README.md")


def readme_as_index(text: str) -> str:
    """README's Markdown with ``](docs/x)`` links made relative to docs/."""
    return re.sub(r"\]\(docs/", "](", text)


def on_files(files: Files, config: Any) -> Files:
    """Add README.md as ``index.md`` (docs/ has no index of its own)."""
    content = readme_as_index(README.read_text(encoding="utf-8"))
    files.append(File.generated(config, "index.md", content=content))
    return files
