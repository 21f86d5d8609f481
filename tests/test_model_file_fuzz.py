"""Property: every field of a model file, set to an extreme of any type, is refused at load with one
``ValueError`` naming the file, or the model loads and its next ``learn`` + ``save`` + ``load`` round-trips.

The fields are every leaf of ``data.json`` (dict keys and list items, the strategy's and pycma's state
included) and every array of ``arrays.npz``, for three small real models (REPS with reuse, DREPS with
IPOP restarts, CMA-ES); the extremes are 0, -1, 2⁶³, ±1e308, NaN, ±inf, "", a wrong type, a list
nested 30 deep. A file that loads and then breaks (a later ``MemoryError``, ``TypeError``,
``ZeroDivisionError``, a ``save`` that writes what ``load`` refuses) fails the property.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hostile_models import ENV, arrays_of, members_of, npz, zip_bytes
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trainers import EpisodicTrainer

Path_ = tuple[Any, ...]
#: Extremes of every JSON type, and values of the wrong type for any field.
VALUES: list[Any] = [
    0, -1, 1, 2**63, -(2**63), 10**30, 1e308, -1e308, math.nan, math.inf, -math.inf, 5e-324, 0.5, "",
    "x", None, True, False, [], {}, [1.0, 2.0], {"a": 1}, json.loads("[" * 30 + "]" * 30),
]  # fmt: skip
#: Arrays set to extremes (the shapes and dtypes stay plausible: the reader bounds them first).
ARRAY_VALUES: list[Any] = [0.0, -1.0, 1e308, -1e308, math.nan, math.inf, 5e-324, 2**62]
BASES = {
    "reps": {"strategy": "reps", "n_rollouts": 5, "n_reuse": 10},
    "restarts": {"strategy": "dreps", "n_rollouts": 5, "restarts": 2},
    "cmaes": {"strategy": "cmaes"},
}


def _leaves(node: Any, path: Path_ = ()) -> Iterator[Path_]:
    """Every path to a value in a JSON tree: dict keys, the first three items of each list, and the
    containers themselves (so a whole mapping or list can be replaced too)."""
    if path:
        yield path
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for index, value in enumerate(node[:3]):
            yield from _leaves(value, (*path, index))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict[str, bytes], list[Path_]]]:
    folder = tmp_path_factory.mktemp("fuzz")
    out = {}
    for name, kwargs in BASES.items():
        model = EpisodicTrainer(ENV, seed=0, **kwargs)
        model.learn(3 * model.rollouts_per_update).save(folder / f"{name}.zip")
        model.env.close()
        members = members_of(folder / f"{name}.zip")
        fields = list(_leaves(json.loads(members["data.json"])))
        fields += [("arrays.npz", key) for key in arrays_of(members)]
        out[name] = (members, fields)
    return out


def _mutated(members: dict[str, bytes], field: Path_, value: Any) -> bytes:
    if field[0] == "arrays.npz":
        arrays = arrays_of(members)
        old = arrays[field[1]]
        arrays[field[1]] = np.full(old.shape, value, dtype=old.dtype if old.dtype.kind == "f" else np.float64)
        return zip_bytes({**members, "arrays.npz": npz(arrays)})
    data = json.loads(members["data.json"])
    node = data
    for key in field[:-1]:
        node = node[key]
    node[field[-1]] = value
    return zip_bytes({**members, "data.json": json.dumps(data).encode()})


def _round_trip(raw: bytes) -> str:
    """``"refused"`` or ``"round-trip"``; anything else raises (and fails the property)."""
    source = io.BytesIO(raw)
    source.name = "fuzzed.zip"
    try:
        model = EpisodicTrainer.load(source, env=ENV)
    except ValueError as err:
        message = str(err)
        assert "fuzzed.zip" in message and "\n" not in message.strip(), message
        return "refused"
    try:
        model.learn(model.rollouts_per_update, reset_num_timesteps=False)
        again = io.BytesIO()
        model.save(again)
        again.name = "again.zip"
        restored = EpisodicTrainer.load(again, env=ENV)
        np.testing.assert_array_equal(restored.strategy.mean, model.strategy.mean)
        assert restored.num_timesteps == model.num_timesteps
    finally:
        model.env.close()
    return "round-trip"


@settings(
    max_examples=400,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_every_field_at_an_extreme_is_refused_or_round_trips(
    data: st.DataObject, corpus: dict[str, tuple[dict[str, bytes], list[Path_]]]
) -> None:
    base = data.draw(st.sampled_from(sorted(corpus)), label="base")
    members, fields = corpus[base]
    field = data.draw(st.sampled_from(fields), label="field")
    values = ARRAY_VALUES if field[0] == "arrays.npz" else VALUES
    value = data.draw(st.sampled_from(values), label="value")
    _round_trip(_mutated(members, field, value))


def test_the_untouched_bases_round_trip(corpus: dict[str, tuple[dict[str, bytes], list[Path_]]]) -> None:
    """The property's other half is reachable: unmutated files load, learn, save and load again."""
    for members, fields in corpus.values():
        assert len(fields) > 20
        assert _round_trip(zip_bytes(members)) == "round-trip"
