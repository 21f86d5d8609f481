"""A corpus of hostile model files, made at test time from real saved models (no committed binaries).

Each entry is a file a user might be handed: a zip or JSON bomb, an ``.npy`` header that lies, a field
set to a value that breaks ``learn()`` later, a string pycma would evaluate. ``tests/test_untrusted_files.py``
loads every one and expects one ``ValueError`` naming the file and the field.

Run as a script to measure the time and peak memory of each refusal (in a fresh process, imports done
first; per file the RSS high-water mark over the RSS before, reset before each file, and the peak of
``tracemalloc``'s traced allocations over those before, numpy's arrays included)::

    python tests/hostile_models.py
"""

from __future__ import annotations

import io
import json
import struct
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ENV = "dreps_gym/Multimodal2D-v0"


@dataclass(frozen=True)
class Hostile:
    """One crafted file: where it is, what it attacks, and the field its refusal must name."""

    name: str
    path: Path
    field: str  # a regex the error message must match besides the file's name


# ---------------------------------------------------------------------------------------------- bases
def base_models(folder: Path) -> dict[str, Path]:
    """Small real models: REPS with reuse, DREPS with IPOP restarts, CMA-ES (a few updates each)."""
    from trainers import EpisodicTrainer

    folder.mkdir(parents=True, exist_ok=True)
    made = {
        "reps": EpisodicTrainer(ENV, strategy="reps", n_rollouts=10, seed=0, n_reuse=20).learn(30),
        "restarts": EpisodicTrainer(ENV, strategy="dreps", n_rollouts=10, seed=0, restarts=2).learn(30),
        "cmaes": EpisodicTrainer(ENV, strategy="cmaes", seed=0).learn(30),
    }
    paths = {}
    for kind, model in made.items():
        paths[kind] = folder / f"base_{kind}.zip"
        model.save(paths[kind])
        model.env.close()
    return paths


def members_of(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_zip(path: Path, members: dict[str, bytes], stored: tuple[str, ...] = ("arrays.npz",)) -> Path:
    """A model zip as the writer makes it (``arrays.npz`` stored, the rest deflated)."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, raw in members.items():
            method = zipfile.ZIP_STORED if name in stored else zipfile.ZIP_DEFLATED
            archive.writestr(name, raw, compress_type=method)
    return path


def arrays_of(members: dict[str, bytes]) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(members["arrays.npz"])) as npz:
        return {key: npz[key] for key in npz.files}


def npz(arrays: dict[str, Any]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    return buffer.getvalue()


def npz_members(entries: dict[str, bytes], method: int = zipfile.ZIP_DEFLATED) -> bytes:
    """An npz from raw ``.npy`` members (``key`` -> bytes), written as given."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for key, raw in entries.items():
            name = key if key.endswith((".npy", ".txt")) else f"{key}.npy"
            archive.writestr(name, raw, compress_type=method)
    return buffer.getvalue()


def npy_raw(arrays: dict[str, np.ndarray]) -> dict[str, bytes]:
    out = {}
    for key, value in arrays.items():
        buffer = io.BytesIO()
        np.save(buffer, value)
        out[key] = buffer.getvalue()
    return out


def npy_header(descr: str, shape: tuple[int, ...], body: bytes = b"", version: int = 1) -> bytes:
    """An ``.npy`` file with a hand-written header (any shape it likes) and ``body``."""
    header = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape!r}, }}"
    return npy_text_header(header, body, version)


def npy_text_header(header: str, body: bytes = b"", version: int = 1) -> bytes:
    """An ``.npy`` file whose header is ``header`` as given (padded as numpy pads), then ``body``."""
    header += " " * (64 - (len(header) + 11) % 64) + "\n"
    size = struct.pack("<H", len(header)) if version == 1 else struct.pack("<I", len(header))
    return b"\x93NUMPY" + bytes([version, 0]) + size + header.encode("latin1") + body


def patch_size(raw: bytes, member: str, size: int) -> bytes:
    """Make ``member`` declare ``size`` uncompressed bytes in its local and central headers (a lie)."""
    data = bytearray(raw)
    name = member.encode()
    for signature, field in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = data.find(signature)
        while at != -1:
            length = 26 if signature == b"PK\x03\x04" else 28
            offset = 30 if signature == b"PK\x03\x04" else 46
            name_len = int.from_bytes(data[at + length : at + length + 2], "little")
            if bytes(data[at + offset : at + offset + name_len]) == name:
                data[at + field : at + field + 4] = struct.pack("<I", size)
            at = data.find(signature, at + 4)
    return bytes(data)


def patch_flag(raw: bytes, member: str, flag: int) -> bytes:
    """Set general-purpose ``flag`` bits of ``member`` in its central header."""
    data = bytearray(raw)
    at = data.find(b"PK\x01\x02")
    while at != -1:
        name_len = int.from_bytes(data[at + 28 : at + 30], "little")
        if bytes(data[at + 46 : at + 46 + name_len]) == member.encode():
            bits = int.from_bytes(data[at + 8 : at + 10], "little") | flag
            data[at + 8 : at + 10] = struct.pack("<H", bits)
        at = data.find(b"PK\x01\x02", at + 4)
    return bytes(data)


def zip_bytes(members: dict[str, bytes], stored: tuple[str, ...] = ("arrays.npz",)) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, raw in members.items():
            method = zipfile.ZIP_STORED if name in stored else zipfile.ZIP_DEFLATED
            archive.writestr(name, raw, compress_type=method)
    return buffer.getvalue()


# ---------------------------------------------------------------------------------------------- edits
def with_data(members: dict[str, bytes], edit: Callable[[dict[str, Any]], Any]) -> dict[str, bytes]:
    data = json.loads(members["data.json"])
    edit(data)
    return {**members, "data.json": json.dumps(data).encode()}


def with_arrays(members: dict[str, bytes], **changes: Any) -> dict[str, bytes]:
    """Arrays replaced (``strategy__cov`` names ``strategy.cov``) or dropped (None)."""
    arrays = arrays_of(members)
    for key, value in changes.items():
        key = key.replace("__", ".")
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = np.asarray(value)
    return {**members, "arrays.npz": npz(arrays)}


def setter(*path: Any, value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        for key in path[:-1]:
            data = data[key]
        data[path[-1]] = value

    return edit


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


def _json_text(members: dict[str, bytes], key: str, raw_value: str) -> dict[str, bytes]:
    """Put ``raw_value`` (JSON text, any size) in place of ``hyperparameters.<key>``."""
    data = json.loads(members["data.json"])
    data["hyperparameters"][key] = "@@HERE@@"
    text = json.dumps(data).replace('"@@HERE@@"', raw_value)
    return {**members, "data.json": text.encode()}


# ---------------------------------------------------------------------------------------------- corpus
def build_corpus(folder: Path) -> list[Hostile]:
    """Make every hostile file in ``folder``; returns them with the field each refusal must name."""
    bases = base_models(folder / "bases")
    reps, restarts, cma = (members_of(bases[k]) for k in ("reps", "restarts", "cmaes"))
    out: list[Hostile] = []

    def add(name: str, field: str, raw: bytes | dict[str, bytes], stored: tuple[str, ...] = ("arrays.npz",)):
        path = folder / f"{name}.zip"
        path.write_bytes(raw if isinstance(raw, bytes) else zip_bytes(raw, stored))
        out.append(Hostile(name, path, field))

    _zip_level(add, reps)
    _json_level(add, reps)
    _npz_level(add, reps)
    _field_level(add, reps, restarts, cma)
    return out


def _zip_level(add: Callable[..., None], reps: dict[str, bytes]) -> None:
    add("not_a_zip", "not a zip archive", b"PK\x05\x06 not really" * 50)
    add("truncated", "not a zip archive|corrupted", zip_bytes(reps)[:700])
    add("too_many_members", "holds 120 members", {**reps, **{f"extra{i}.txt": b"x" for i in range(116)}})
    add("encrypted_member", r"data\.json: encrypted", patch_flag(zip_bytes(reps), "data.json", 0x1))
    add("data_json_declares_600MB", r"data\.json: declares 629,145,600 bytes",
        patch_size(zip_bytes(reps), "data.json", 600 * 2**20))  # fmt: skip
    padded = reps["data.json"] + b" " * (5 * 2**20)
    add("data_json_real_5MiB", r"data\.json: declares 5,", {**reps, "data.json": padded})
    add("data_json_lies_small", r"data\.json", patch_size(zip_bytes(reps), "data.json", 40))
    add("arrays_declare_2GB", r"arrays\.npz: declares 2,147,483,648 bytes",
        patch_size(zip_bytes(reps), "arrays.npz", 2**31))  # fmt: skip
    add("version_declares_10MB", r"version\.txt: declares", patch_size(zip_bytes(reps), "version.txt", 10**7))
    add("system_info_6MB", r"system_info\.txt: declares", {**reps, "system_info.txt": b"x" * 6 * 2**20})
    add("deflated_arrays_declare_100MB", r"arrays\.npz: compressed in the zip",
        patch_size(zip_bytes(reps, stored=()), "arrays.npz", 100 * 2**20))  # fmt: skip
    ppmd = bytearray(zip_bytes(reps))
    at = ppmd.find(b"PK\x01\x02")
    while at != -1:
        ppmd[at + 10 : at + 12] = (98).to_bytes(2, "little")
        at = ppmd.find(b"PK\x01\x02", at + 4)
    add("unsupported_compression", r"data\.json: compression method 98", bytes(ppmd))


def _json_level(add: Callable[..., None], reps: dict[str, bytes]) -> None:
    add("json_nested_200000", r"hyperparameters\.env_kwargs.*nested deeper than 32",
        _json_text(reps, "env_kwargs", _deep(200_000)))  # fmt: skip
    add("json_nested_40", r"hyperparameters\.env_kwargs.*nested deeper than 32",
        _json_text(reps, "env_kwargs", _deep(40)))  # fmt: skip
    add("json_100000_digit_int", r"hyperparameters\.seed: a number written with 100,000 characters",
        _json_text(reps, "seed", "9" * 100_000))  # fmt: skip
    add("json_long_float", r"hyperparameters\.verbose: a number written with 5,002 characters",
        _json_text(reps, "verbose", "0." + "1" * 5000))  # fmt: skip
    add("json_200000_lists", r"data\.json: holds 200,0\d\d lists",
        _json_text(reps, "env_kwargs", "[" + ",".join(["[]"] * 199_999) + "]"))  # fmt: skip
    add("json_not_utf8", r"data\.json: not UTF-8", {**reps, "data.json": b"\xff\xfe{}"})
    add("json_syntax", r"data\.json: not JSON", {**reps, "data.json": b'{"format": '})
    add("json_not_an_object", r"data\.json is not dreps-gym trainer data", {**reps, "data.json": b"[1, 2]"})


def _npz_level(add: Callable[..., None], reps: dict[str, bytes]) -> None:
    arrays = arrays_of(reps)
    raw = npy_raw(arrays)
    add("npz_not_a_zip", r"arrays\.npz", {**reps, "arrays.npz": b"garbage" * 20})
    huge = npy_header("<f8", (10**12,))
    add("npy_shape_10e12", r"arrays\.npz: init_std: declares shape \(1000000000000,\)",
        {**reps, "arrays.npz": npz_members({**raw, "init_std": huge})})  # fmt: skip
    bomb = np.zeros(4_000_000)  # 32 MB of zeros: a 30 KB member, ~1 KB after the outer deflate
    add("double_deflated_bomb", r"arrays\.npz: strategy\.buffer_thetas: declares shape \(2000000, 2\)",
        {**reps, "arrays.npz": npz({**arrays, "strategy.buffer_thetas": bomb.reshape(-1, 2)})},
        stored=())  # fmt: skip
    add(
        "npy_declares_more_than_it_has",
        r"arrays\.npz: strategy\.cov: its header",
        {**reps, "arrays.npz": npz_members({**raw, "strategy.cov": npy_header("<f8", (2, 2), b"\0" * 8)})},
    )
    add("init_mean_2d", r"arrays\.npz: init_mean: declares shape \(2, 2\)",
        {**reps, "arrays.npz": npz({**arrays, "init_mean": np.zeros((2, 2))})})  # fmt: skip
    add(
        "init_mean_dim_10e6",
        r"arrays\.npz: init_mean: declares shape \(1000000,\)",
        {**reps, "arrays.npz": npz_members({**raw, "init_mean": npy_header("<f8", (10**6,))})},
    )
    add(
        "object_array",
        r"arrays\.npz: init_std: holds Python objects \(a pickle\)",
        {**reps, "arrays.npz": npz_members({**raw, "init_std": npy_header("|O", (2,), b"\0" * 16)})},
    )
    for kind, descr in (("string", "<U4"), ("complex", "<c16"), ("bytes", "|V8")):
        add(
            f"{kind}_array",
            r"arrays\.npz: strategy\.mean: must be a numeric array",
            {
                **reps,
                "arrays.npz": npz_members({**raw, "strategy.mean": npy_header(descr, (2,), b"\0" * 64)}),
            },
        )
    add(
        "npy_version_3",
        r"arrays\.npz: strategy\.mean: bad \.npy header",
        {**reps, "arrays.npz": npz_members({**raw, "strategy.mean": npy_header("<f8", (2,), version=3)})},
    )
    add(
        "npy_garbage_header",
        r"arrays\.npz: strategy\.mean: bad \.npy header",
        {
            **reps,
            "arrays.npz": npz_members({**raw, "strategy.mean": b"\x93NUMPY\x01\x00\x10\x00{'descr': 1}"}),
        },
    )
    add(
        "npy_header_1MB",
        r"arrays\.npz: strategy\.mean: bad \.npy header",
        {
            **reps,
            "arrays.npz": npz_members(
                {**raw, "strategy.mean": b"\x93NUMPY\x02\x00" + struct.pack("<I", 2**20) + b" " * 2**20}
            ),
        },
    )
    add(
        "npz_5000_arrays",
        r"arrays\.npz: holds 5,000 arrays",
        {
            **reps,
            "arrays.npz": npz_members({f"a{i}": raw["init_mean"] for i in range(5000)}, zipfile.ZIP_STORED),
        },
    )
    unclosed = (
        b"\x93NUMPY\x01\x00\x40\x00{'descr': '<f8', 'fortran_order': False, 'shape': (2," + b" " * 4 + b"\n"
    )
    add("npy_header_unclosed_bracket", r"arrays\.npz: strategy\.mean: bad \.npy header",
        {**reps, "arrays.npz": npz_members({**raw, "strategy.mean": unclosed + b"\0" * 16})})  # fmt: skip
    add("npz_not_npy", r"arrays\.npz: notes\.txt: not an \.npy array",
        {**reps, "arrays.npz": npz_members({**raw, "notes.txt": b"hello"})})  # fmt: skip
    add("npy_five_axes", r"arrays\.npz: strategy\.mean: declares shape \(1, 1, 1, 1, 2\)",
        {**reps, "arrays.npz": npz({**arrays, "strategy.mean": np.zeros((1, 1, 1, 1, 2))})})  # fmt: skip
    many = {f"strategy.pad{i}": npy_header("<f8", (400_000,), b"") for i in range(8)}
    add("arrays_over_the_budget", r"arrays\.npz: strategy\.pad\d: .*bytes in all",
        {**reps, "arrays.npz": npz_members({**raw, **many})})  # fmt: skip
    add(
        "npy_truncated_body",
        r"arrays\.npz: strategy\.cov",
        {
            **reps,
            "arrays.npz": patch_size(
                npz_members({**raw, "strategy.cov": raw["strategy.cov"][:-8]}, zipfile.ZIP_STORED),
                "strategy.cov.npy",
                len(raw["strategy.cov"]),
            ),
        },
    )
    add(
        "cov_nan", r"strategy\.cov holds NaN or inf", with_arrays(reps, strategy__cov=np.full((2, 2), np.nan))
    )
    add("cov_not_pd", r"strategy\.cov is not positive definite",
        with_arrays(reps, strategy__cov=np.array([[1.0, 2.0], [2.0, 1.0]])))  # fmt: skip
    add("batch_covs_not_pd", r"strategy\.batch_covs is not positive definite",
        with_arrays(reps, strategy__batch_covs=-np.ones((3, 2, 2))))  # fmt: skip


def _field_level(
    add: Callable[..., None], reps: dict[str, bytes], restarts: dict[str, bytes], cma: dict[str, bytes]
) -> None:
    rng = ("strategy", "state", "rng")
    add(
        "rng_state_negative",
        r"strategy\.state: rng\.state\.state",
        with_data(reps, setter(*rng, "state", "state", value=-1)),
    )
    add(
        "rng_state_2e200",
        r"strategy\.state: rng\.state\.inc",
        with_data(reps, setter(*rng, "state", "inc", value=2**200)),
    )
    add(
        "rng_has_uint32_5",
        r"strategy\.state: rng\.has_uint32",
        with_data(reps, setter(*rng, "has_uint32", value=5)),
    )
    add("predict_rng_other_generator", r"predict_rng",
        with_data(reps, setter("predict_rng", "bit_generator", value="MT19937")))  # fmt: skip
    params = ("strategy", "params")
    add("cma_option_eval_string", r"cma_options\.tolfun",
        with_data(cma, setter(*params, "cma_options", value={"tolfun": "9**9**8"})))  # fmt: skip
    add(
        "cma_option_list_of_strings",
        r"cma_options\.CMA_active",
        with_data(cma, setter(*params, "cma_options", value={"CMA_active": ["__import__('os')"]})),
    )
    add("cma_popsize_10e9", r"popsize", with_data(cma, setter(*params, "popsize", value=10**9)))
    values = ("strategy", "state", "cma", "values")
    add("cma_mu_10e8", r"cma_options\.CMA_mu",
        with_data(cma, setter(*params, "cma_options", value={"CMA_mu": 10**8})))  # fmt: skip
    add("cma_mu_past_the_population", r"cma_options\.CMA_mu: 1,000 parents",
        with_data(cma, setter(*params, "cma_options", value={"CMA_mu": 1000})))  # fmt: skip
    add("cma_option_writes_files", r"cma_options\.verb_log: not an option",
        with_data(cma, setter(*params, "cma_options", value={"verb_log": 1})))  # fmt: skip
    add("cma_c1_dynamic_string", r"cma\.c1_dynamic: a string",
        with_data(cma, setter(*values, "c1_dynamic", value="x")))  # fmt: skip
    add("cma_cs_2e63", r"cma\.adapt_sigma\.cs: integers lie within",
        with_data(cma, setter(*values, "adapt_sigma.cs", value=2**63)))  # fmt: skip
    add("cma_state_popsize_10e9", r"cma\.popsize",
        with_data(cma, setter("strategy", "state", "cma", "popsize", value=10**9)))  # fmt: skip
    add("cma_countiter_string", r"cma\.countiter",
        with_data(cma, setter("strategy", "state", "cma", "values", "countiter", value="3")))  # fmt: skip
    add("cma_restart_past_restarts", r"cma\.restart",
        with_data(cma, setter("strategy", "state", "cma", "restart", value=1000)))  # fmt: skip
    hyper = ("hyperparameters",)
    add(
        "env_dim_10e9",
        r"env_kwargs.*dim",
        with_data(reps, setter(*hyper, "env_kwargs", value={"dim": 10**9})),
    )
    add("env_n_optima_10e9", r"env_kwargs.*n_optima",
        with_data(reps, setter(*hyper, "env_kwargs", value={"n_optima": 10**9})))  # fmt: skip
    add("n_rollouts_10e30", r"n_rollouts", with_data(reps, setter(*hyper, "n_rollouts", value=10**30)))
    add("n_envs_10e6", r"n_envs", with_data(reps, setter(*hyper, "n_envs", value=10**6)))
    add("n_reuse_10e12", r"n_reuse", with_data(reps, setter(*params, "n_reuse", value=10**12)))
    batches = arrays_of(reps)["strategy.buffer_batch"]
    stray = np.where(batches == batches.max(), 99, batches)
    add("batch_id_out_of_range", r"strategy\.buffer_batch", with_arrays(reps, strategy__buffer_batch=stray))
    add(
        "batch_ids_not_integers",
        r"batch_ids",
        with_data(reps, setter("strategy", "state", "batch_ids", value=["a"])),
    )
    rewards = arrays_of(reps)["strategy.buffer_rewards"]
    add(
        "buffer_rewards_short",
        r"strategy\.buffer_rewards",
        with_arrays(reps, strategy__buffer_rewards=rewards[:-3]),
    )
    add("buffer_longer_than_n_reuse", r"strategy\.buffer_thetas",
        with_data(reps, setter("strategy", "state", "params", "n_reuse", value=5)))  # fmt: skip
    state = ("strategy", "state", "restart")
    add("restart_count_1000", r"restart", with_data(restarts, setter(*state, "restart", value=1000)))
    add("restart_count_5000", r"restart", with_data(restarts, setter(*state, "restart", value=5000)))
    add("population0_10e9", r"population0", with_data(restarts, setter(*state, "population0", value=10**9)))
    add("optima_rewards_mismatch", r"optima",
        with_data(restarts, setter(*state, "optima_rewards", value=[1.0, 2.0, 3.0])))  # fmt: skip
    add("restarts_10e9", r"restarts", with_data(restarts, setter(*params, "restarts", value=10**9)))
    add("num_timesteps_float", r"num_timesteps", with_data(reps, setter("num_timesteps", value=1e300)))
    add("num_timesteps_10e99", r"num_timesteps is at most 2\*\*53",
        with_data(reps, setter("num_timesteps", value=10**99)))  # fmt: skip
    add("strategy_n_updates_10e19", r"strategy\.state: n_updates",
        with_data(reps, setter("strategy", "state", "n_updates", value=10**19)))  # fmt: skip
    add(
        "max_backtracks_2e63",
        r"max_backtracks",
        with_data(restarts, setter(*params, "max_backtracks", value=2**63)),
    )
    add("rho_1e308", r"rho", with_data(restarts, setter(*params, "rho", value=1e308)))
    add("params_choose_tensorboard_log", r"strategy\.params\.tensorboard_log",
        with_data(reps, setter(*params, "tensorboard_log", value="../elsewhere")))  # fmt: skip
    add("hyperparameters_unknown_key", r"hyperparameters\.init_mean: not a saved trainer setting",
        with_data(reps, setter(*hyper, "init_mean", value=[0.0, 0.0])))  # fmt: skip
    add("env_id_imports_a_module", r"env_id",
        with_data(reps, setter("env_id", value="some_module_never_imported:Task-v0")))  # fmt: skip


# ---------------------------------------------------------------------------------------------- measuring
def _status(key: str) -> int:
    """A ``/proc/self/status`` figure in KiB (``VmRSS``, ``VmHWM``: the peak since the last reset)."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith(key))


def refuse_all(corpus: list[Hostile], bases: list[Path]) -> list[dict[str, Any]]:
    """Load every file (in this process, after warming up on ``bases``); the outcome of each refusal with
    its time and peak memory (the RSS peak over the RSS before, reset before each file). Meant for a
    child process: the address space is capped, so a regression fails instead of taking the machine."""
    import resource
    import time
    import tracemalloc

    from trainers import EpisodicTrainer

    for base in bases:  # every import and first-use cost (pycma's too) paid before measuring
        EpisodicTrainer.load(base, env=ENV).env.close()
    size = int(Path("/proc/self/statm").read_text().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (size + 2**30, size + 2**30))
    rows = []
    tracemalloc.start()
    for item in corpus:
        Path("/proc/self/clear_refs").write_text("5")  # the peak (VmHWM) restarts from the current RSS
        tracemalloc.reset_peak()
        traced = tracemalloc.get_traced_memory()[0]
        before, start = _status("VmRSS:"), time.perf_counter()
        try:
            EpisodicTrainer.load(item.path, env=ENV).env.close()
            kind, message = "loaded", ""
        except BaseException as err:
            kind, message = type(err).__name__, str(err)
        seconds = time.perf_counter() - start
        peak = (_status("VmHWM:") - before) / 1024
        allocated = (tracemalloc.get_traced_memory()[1] - traced) / 2**20
        rows.append({"name": item.name, "kind": kind, "message": message, "seconds": seconds, "mib": peak,
                     "allocated": allocated})  # fmt: skip
    tracemalloc.stop()
    return rows


def refuse_in_child(folder: Path, timeout: float = 600) -> list[dict[str, Any]]:
    """Build the corpus in ``folder`` and run :func:`refuse_all` on it in a fresh process."""
    import os
    import subprocess

    root = Path(__file__).resolve().parents[1]
    code = (
        "import json, sys; from pathlib import Path; import hostile_models as h; "
        f"corpus = h.build_corpus(Path({str(folder)!r})); "
        f"bases = sorted(Path({str(folder)!r}, 'bases').glob('*.zip')); "
        "print(json.dumps(h.refuse_all(corpus, bases)))"
    )
    paths = [str(root), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=root, timeout=timeout
    )
    if done.returncode != 0:
        raise RuntimeError(f"the corpus process failed ({done.returncode}): {done.stderr[-3000:]}")
    return json.loads(done.stdout.splitlines()[-1])


if __name__ == "__main__":
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = refuse_in_child(Path(tmp))
    print(f"{'file':34} {'outcome':12} {'seconds':>8} {'RSS peak MiB':>13} {'allocated MiB':>14}")
    for row in rows:
        figures = f"{row['seconds']:8.3f} {row['mib']:13.1f} {row['allocated']:14.2f}"
        print(f"{row['name']:34} {row['kind']:12} {figures}")
    worst = {key: max(r[key] for r in rows) for key in ("seconds", "mib", "allocated")}
    print(
        f"{len(rows)} files; worst time {worst['seconds']:.3f} s, worst RSS peak {worst['mib']:.1f} MiB, "
        f"worst allocation peak {worst['allocated']:.2f} MiB"
    )
