"""Model files are untrusted data: every hostile file of the corpus is refused with one ``ValueError``
naming the file and the field, quickly, and nothing in a file chooses where outputs go.

The corpus (``tests/hostile_models.py``) is built at test time from real saved models; run that module as
a script to measure each refusal's time and peak memory in a fresh process.
"""

from __future__ import annotations

import re
import time

import pytest
from hostile_models import ENV, Hostile, build_corpus

from trainers import EpisodicTrainer

#: Generous: a refusal takes milliseconds (see the script's figures); CI machines can be slow and loaded.
SECONDS_PER_REFUSAL = 5.0


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> list[Hostile]:
    return build_corpus(tmp_path_factory.mktemp("hostile"))


def test_the_corpus_is_large_and_its_bases_load(corpus: list[Hostile]) -> None:
    assert len(corpus) >= 40
    assert len({h.name for h in corpus}) == len(corpus)
    for base in sorted((corpus[0].path.parent / "bases").glob("*.zip")):
        EpisodicTrainer.load(base, env=ENV).env.close()


def test_every_hostile_file_is_refused_naming_the_file_and_the_field(corpus: list[Hostile]) -> None:
    problems = []
    for hostile in corpus:
        start = time.perf_counter()
        try:
            EpisodicTrainer.load(hostile.path, env=ENV).env.close()
        except ValueError as err:
            message = str(err)
            if hostile.path.name not in message or not re.search(hostile.field, message):
                problems.append(f"{hostile.name}: {message[:300]!r} does not name {hostile.field!r}")
            elif "\n" in message.strip():
                problems.append(f"{hostile.name}: the message is not one line: {message[:300]!r}")
        except BaseException as err:
            problems.append(f"{hostile.name}: {type(err).__name__}: {str(err)[:300]}")
        else:
            problems.append(f"{hostile.name}: loaded")
        elapsed = time.perf_counter() - start
        if elapsed > SECONDS_PER_REFUSAL:
            problems.append(f"{hostile.name}: took {elapsed:.1f} s")
    assert not problems, "\n".join(problems)
