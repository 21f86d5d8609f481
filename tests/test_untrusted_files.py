"""Model files are untrusted data: every hostile file of the corpus is refused with one ``ValueError``
naming the file and the field, quickly and in little memory; and nothing in a file chooses a path.

The corpus (``tests/hostile_models.py``) is built at test time from real saved models and loaded in a
child process whose address space is capped, so that a regression fails the test instead of hanging it
or exhausting the machine. Run that module as a script for each refusal's time and peak memory.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hostile_models import ENV, members_of, refuse_in_child, zip_bytes

from trainers import EpisodicTrainer

#: Generous: refusals take milliseconds (the script's figures); CI machines can be slow and loaded.
SECONDS_PER_REFUSAL = 5.0
#: Memory is not load-dependent: the promised bound.
MIB_PER_REFUSAL = 100.0
Refusals = tuple[Path, list[dict]]


@pytest.fixture(scope="module")
def refusals(tmp_path_factory: pytest.TempPathFactory) -> Refusals:
    folder = tmp_path_factory.mktemp("hostile")
    return folder, refuse_in_child(folder)


def test_every_hostile_file_is_refused_naming_the_file_and_the_field(refusals: Refusals) -> None:
    from hostile_models import build_corpus  # the same names and fields the child loaded

    folder, rows = refusals
    fields = {h.name: h.field for h in build_corpus(folder / "again")}
    assert len(rows) >= 40 and {r["name"] for r in rows} == set(fields)
    problems = []
    for row in rows:
        name, message = row["name"], row["message"]
        if row["kind"] != "ValueError":
            problems.append(f"{name}: {row['kind']} {message[:300]!r}")
        elif f"{name}.zip" not in message or not re.search(fields[name], message):
            problems.append(f"{name}: {message[:300]!r} does not name the file and {fields[name]!r}")
        elif "\n" in message.strip():
            problems.append(f"{name}: the message is not one line")
        if row["seconds"] > SECONDS_PER_REFUSAL or row["mib"] > MIB_PER_REFUSAL:
            problems.append(f"{name}: took {row['seconds']:.2f} s and {row['mib']:.0f} MiB")
    assert not problems, "\n".join(problems)


def test_the_corpus_bases_load_and_learn(refusals: Refusals) -> None:
    """The refusals come from the edits: the untouched files load, and learn() goes on from them."""
    folder, _ = refusals
    for base in sorted((folder / "bases").glob("*.zip")):
        model = EpisodicTrainer.load(base, env=ENV)
        model.learn(model.rollouts_per_update, reset_num_timesteps=False)
        model.env.close()


def test_a_model_file_never_chooses_where_outputs_go(tmp_path: Path) -> None:
    """A file's ``tensorboard_log`` is ignored (older files stored one); the caller's is used."""
    path = tmp_path / "model.zip"
    EpisodicTrainer(ENV, strategy="reps", n_rollouts=10, seed=0).learn(10).save(path)
    chosen = tmp_path / "chosen_by_the_file"
    members = members_of(path)
    data = json.loads(members["data.json"])
    assert "tensorboard_log" not in data["hyperparameters"]  # nothing saved names a path
    data["hyperparameters"]["tensorboard_log"] = str(chosen)
    edited = tmp_path / "edited.zip"
    edited.write_bytes(zip_bytes({**members, "data.json": json.dumps(data).encode()}))
    model = EpisodicTrainer.load(edited, env=ENV)
    assert model.tensorboard_log is None
    model.learn(20, reset_num_timesteps=False)
    assert not chosen.exists()
    mine = tmp_path / "mine"
    model = EpisodicTrainer.load(edited, env=ENV, tensorboard_log=str(mine))
    model.learn(20, reset_num_timesteps=False)
    assert not chosen.exists() and any(mine.rglob("events.out.tfevents*"))


def test_what_save_writes_is_what_load_accepts(tmp_path: Path) -> None:
    """``arrays.npz`` is stored in the zip (compressed inside), so headers are read without inflating."""
    path = tmp_path / "model.zip"
    model = EpisodicTrainer(ENV, strategy="dreps", n_rollouts=10, seed=0).learn(30)
    model.save(path)
    with zipfile.ZipFile(path) as archive:
        assert archive.getinfo("arrays.npz").compress_type == zipfile.ZIP_STORED
    restored = EpisodicTrainer.load(path, env=ENV)
    np.testing.assert_array_equal(restored.strategy.cov, model.strategy.cov)
