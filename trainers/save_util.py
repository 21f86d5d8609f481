"""The model-file format of :class:`trainers.trainer.EpisodicTrainer`, kept apart from the training loop.

A model file is a zip archive (like SB3's) with three members, all of them plain data:

* ``version.txt`` — ``dreps-gym-trainer <format version>`` and the dreps-gym version that wrote it;
* ``data.json`` — settings, counters, random-generator states and the strategy's JSON state;
* ``arrays.npz`` — the numeric arrays (initial mean/std, the strategy's arrays), compressed inside and
  stored uncompressed in the zip; read by :mod:`trainers.untrusted`, which never unpickles;

plus an optional ``system_info.txt`` (SB3's ``get_system_info``). Nothing in a model file is ever
unpickled or imported from: a file can only hand numbers, strings and arrays to the code that reads it,
every size it declares is bounded before it is read (:mod:`trainers.untrusted`), and every way a file
can be wrong ends in one ``ValueError`` that names the file and the field.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import secrets
import zipfile
import zlib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from dreps_gym.limits import MAX_COUNT
from dreps_gym.validation import short_repr
from trainers.untrusted import (
    MEMBER_LIMITS,
    check_array_sizes,
    check_members,
    npz_view,
    read_arrays,
    read_json,
    read_member,
)

#: Written into ``version.txt`` and ``data.json``; ``load`` refuses anything else.
FORMAT_NAME = "dreps-gym-trainer"
#: Bumped whenever the save layout changes (2: CMA-ES state as arrays, ``system_info.txt``).
FORMAT_VERSION = 2
#: Versions this code reads (a version-1 CMA-ES file held a pickle and is refused by the strategy).
READABLE_VERSIONS = (1, 2)
MEMBERS = ("data.json", "arrays.npz", "version.txt")
SYSTEM_INFO = "system_info.txt"
#: Top-level keys every ``data.json`` has.
DATA_KEYS = ("strategy", "hyperparameters", "num_timesteps", "n_updates", "predict_rng")

PathOrFile = str | Path | IO[bytes]
#: Errors that a damaged or hand-edited field turns into inside the code that consumes it.
_FIELD_ERRORS = (
    KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError, np.linalg.LinAlgError,
)  # fmt: skip


def json_default(obj: Any) -> Any:
    """Let numpy scalars and arrays inside strategy parameters/state go into JSON."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"cannot store {type(obj).__name__} in a dreps-gym model file")


def describe(source: PathOrFile) -> str:
    """How messages name a model file: its path, or a file object's ``name`` if it has one."""
    if isinstance(source, (str, Path)):
        return str(source)
    return str(getattr(source, "name", "<file object>"))


def is_file_object(source: Any) -> bool:
    return hasattr(source, "read") or hasattr(source, "write")


# ---------------------------------------------------------------------------------------------- writing
def write_model_file(
    target: PathOrFile, data: Mapping[str, Any], arrays: Mapping[str, np.ndarray], version_line: str
) -> PathOrFile:
    """Write the archive to a path (``.zip`` appended when missing, as SB3 does) or a file object.

    A path is replaced atomically: the archive is written to a temporary file in the same folder, synced
    to disk, then renamed over the target (and the folder synced), so a crash or an error mid-write
    leaves the previous model whole and no partial file behind. Nothing is written that
    :func:`read_model_file` would refuse (sizes, and the values :func:`check_data` bounds).
    """
    text = json.dumps(data, default=json_default, indent=1)
    if len(text.encode("utf-8")) > MEMBER_LIMITS["data.json"]:
        raise ValueError(
            f"cannot save: data.json would hold {len(text):,} bytes, more than the "
            f"{MEMBER_LIMITS['data.json']:,} a model file may (load would refuse it)"
        )
    sizes = ((key, np.shape(value), np.asarray(value).dtype.itemsize) for key, value in arrays.items())
    check_array_sizes(sizes, int(np.size(arrays["init_mean"])), "cannot save")  # load would refuse it
    check_data("cannot save", json.loads(text), arrays)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # compressed inside, stored in the zip: see trainers.untrusted
    if is_file_object(target):
        _write_archive(target, text, buffer.getvalue(), version_line)  # type: ignore[arg-type]
        return target
    path = Path(target)  # type: ignore[arg-type]
    if path.suffix != ".zip":
        path = path.with_name(path.name + ".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    _replace_atomically(path, lambda handle: _write_archive(handle, text, buffer.getvalue(), version_line))
    return path


def _write_archive(handle: IO[bytes], text: str, npz: bytes, version_line: str) -> None:
    with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("data.json", text)
        archive.writestr("arrays.npz", npz, compress_type=zipfile.ZIP_STORED)
        archive.writestr("version.txt", f"{FORMAT_NAME} {FORMAT_VERSION}\n{version_line}\n")
        archive.writestr(SYSTEM_INFO, system_info_text())


def _replace_atomically(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """``write`` into a temporary file beside ``path``, fsync it, rename it over ``path``, fsync the folder;
    on any failure the temporary file is removed and ``path`` is untouched."""
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    # created as open() creates files (0o666 less the umask), not mkstemp's 0o600: a model stays readable
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    """Make the rename durable (POSIX; a no-op where a folder cannot be opened, as on Windows)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def system_info_text() -> str:
    """SB3's system-info block (OS, Python, numpy, ...), saved like SB3 saves it."""
    from stable_baselines3.common.utils import get_system_info

    return get_system_info(print_info=False)[1]


# ---------------------------------------------------------------------------------------------- reading
def read_model_file(source: PathOrFile) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read and check a saved model: ``(data, arrays)`` or a ``ValueError`` saying what is wrong."""
    data, arrays, _ = read_model_archive(source)
    return data, arrays


def read_model_archive(source: PathOrFile) -> tuple[dict[str, Any], dict[str, np.ndarray], str]:
    """:func:`read_model_file` plus the saved ``system_info.txt`` ("" when the file has none).

    Every member is read as untrusted bytes (:mod:`trainers.untrusted`): sizes, nesting, digits and
    array shapes are bounded before anything is read.
    """
    source = _resolve(source)
    name = describe(source)
    if not zipfile.is_zipfile(source):
        raise ValueError(f"{name} is not a dreps-gym model file (not a zip archive)")
    try:
        with _opened(source) as handle, zipfile.ZipFile(handle) as archive:
            data, arrays, info = _read_members(archive, handle, name)
    except NotImplementedError as err:  # zipfile's answer to an unsupported compression method
        raise ValueError(f"{name}: unsupported zip compression ({err}); re-save it with dreps-gym") from err
    except (
        zipfile.BadZipFile,
        zlib.error,
        json.JSONDecodeError,
        UnicodeDecodeError,
        OSError,
        EOFError,
        RecursionError,
    ) as err:
        raise ValueError(f"{name} is a corrupted dreps-gym model file: {err}") from err
    check_data(name, data, arrays)
    return data, arrays, info


def _read_members(
    archive: zipfile.ZipFile, handle: IO[bytes], name: str
) -> tuple[Any, dict[str, np.ndarray], str]:
    check_members(archive, name)
    missing = [m for m in MEMBERS if m not in archive.namelist()]
    if missing:
        raise ValueError(f"{name} is not a dreps-gym model file (missing {', '.join(missing)})")
    _check_version(name, read_member(archive, "version.txt", name).decode("utf-8", errors="replace"))
    data = read_json(read_member(archive, "data.json", name), name)
    arrays = read_arrays(npz_view(archive, handle, name), name)
    info = ""
    if SYSTEM_INFO in archive.namelist():
        info = read_member(archive, SYSTEM_INFO, name).decode("utf-8", "replace")
    return data, arrays, info


@contextlib.contextmanager
def _opened(source: PathOrFile) -> Iterator[IO[bytes]]:
    """A binary handle on the model file (a given file object is used as it is, from its start)."""
    if is_file_object(source):
        source.seek(0)  # type: ignore[union-attr]
        yield source  # type: ignore[misc]
        return
    with open(source, "rb") as handle:  # type: ignore[arg-type]
        yield handle


def _resolve(source: PathOrFile) -> PathOrFile:
    if is_file_object(source):
        return source
    path = Path(source)  # type: ignore[arg-type]
    if not path.exists() and path.with_name(path.name + ".zip").exists():
        path = path.with_name(path.name + ".zip")
    if not path.is_file():
        raise FileNotFoundError(f"no model file at {path}")
    return path


def check_data(name: str, data: Any, arrays: Mapping[str, np.ndarray]) -> None:
    """The file-level checks of ``data.json`` and the initial arrays: ``load`` refuses what fails them,
    and ``save`` runs them too before writing, so it never writes a file ``load`` would refuse."""
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise ValueError(f"{name}: data.json is not dreps-gym trainer data")
    for key in DATA_KEYS:
        if key not in data:
            raise ValueError(f"{name} is a corrupted dreps-gym model file: data.json lacks {key!r}")
    for key in ("num_timesteps", "n_updates"):
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{name}: data.json: {key} must be an integer >= 0, got {short_repr(value)}")
        if value > MAX_COUNT:
            raise ValueError(f"{name}: data.json: {key} is at most 2**53, got {short_repr(value)}")
    for key in ("strategy", "hyperparameters"):
        if not isinstance(data[key], dict):
            raise ValueError(f"{name}: data.json: {key} must be a mapping, got {type(data[key]).__name__}")
    strategy = data["strategy"]
    for key, kind in (("params", dict), ("state", dict), ("class", str)):
        if not isinstance(strategy.get(key), kind):
            raise ValueError(f"{name}: data.json: strategy.{key} is missing or not a {kind.__name__}")
    for key in ("init_mean", "init_std"):
        if key not in arrays:
            raise ValueError(f"{name} is a corrupted dreps-gym model file: arrays.npz lacks {key!r}")
        check_finite(name, key, arrays[key])


def _check_version(name: str, text: str) -> None:
    fields = text.split()
    if len(fields) < 2 or fields[0] != FORMAT_NAME:
        raise ValueError(f"{name} is not a dreps-gym model file (version.txt says {text[:40]!r})")
    if not fields[1].isdigit() or int(fields[1]) not in READABLE_VERSIONS:
        raise ValueError(
            f"{name} uses model format version {fields[1]}; this dreps-gym reads version "
            f"{' or '.join(map(str, READABLE_VERSIONS))}"
        )


# ---------------------------------------------------------------------------------------------- validation
@contextlib.contextmanager
def field_errors(name: str, field: str) -> Iterator[None]:
    """Turn whatever a bad value raises while it is consumed into one ``ValueError`` naming the field."""
    try:
        yield
    except _FIELD_ERRORS as err:
        message = f"missing {err.args[0]!r}" if isinstance(err, KeyError) and err.args else err
        raise ValueError(f"{name}: {field}: {message}") from err


def check_finite(name: str, field: str, array: np.ndarray) -> None:
    """Numeric arrays only (no strings, objects), and no NaN/inf among floats."""
    if array.dtype.kind not in "biuf":
        raise ValueError(f"{name}: {field} must be a numeric array, got dtype {array.dtype}")
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: {field} holds NaN or inf")


#: Strategy arrays added after the format's first version: a file saved before them has none, and the
#: strategy's ``set_state`` fills the value it was trained with (a restarting CMA-ES saved before the
#: restart controller kept no optima).
OPTIONAL_ARRAYS = frozenset({"step_size_path", "optima_means", "optima_covs"})


def check_strategy_arrays(
    name: str, arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], dim: int
) -> None:
    """Compare a file's strategy arrays with those of a freshly built strategy of the same kind.

    Every array the fresh strategy has must be present (dotted names such as ``cma.sm.C`` excepted: they
    mirror a library object whose attributes come and go, and the strategy checks them itself; and
    :data:`OPTIONAL_ARRAYS`, which older files lack) with the
    same kind of dtype, the same number of axes and the same sizes after the first axis (the first is a
    buffer length that grows); the policy's ``mean``/``cov`` must have shape ``(D,)``/``(D, D)``; every
    float must be finite and every covariance symmetric PD.
    """
    for key, value in arrays.items():
        check_finite(name, f"strategy.{key}", np.asarray(value))
    for key, ref in reference.items():
        field = f"strategy.{key}"
        if key not in arrays:
            if "." in key or key in OPTIONAL_ARRAYS:
                continue
            raise ValueError(f"{name}: arrays.npz lacks {field!r}")
        value = arrays[key]
        check_finite(name, field, value)
        same_kind = (value.dtype.kind == "f") == (np.asarray(ref).dtype.kind == "f")
        if not same_kind or value.ndim != np.ndim(ref) or value.shape[1:] != np.shape(ref)[1:]:
            raise ValueError(
                f"{name}: {field} has shape {value.shape} and dtype {value.dtype}; expected "
                f"{np.shape(ref)} ({np.asarray(ref).dtype}) up to the first axis"
            )
    expected = {"mean": (dim,), "cov": (dim, dim)}
    for key, shape in expected.items():
        if key in arrays and arrays[key].shape != shape:
            raise ValueError(f"{name}: strategy.{key} has shape {arrays[key].shape}, expected {shape}")
    for key, value in arrays.items():
        if key.endswith(("cov", "covs")) and value.ndim >= 2:
            check_covariances(name, f"strategy.{key}", value)


def check_covariances(name: str, field: str, covs: np.ndarray) -> None:
    """Each trailing ``(D, D)`` matrix must be finite, symmetric and positive definite."""
    check_finite(name, field, covs)
    if covs.shape[-1] != covs.shape[-2]:
        raise ValueError(f"{name}: {field} must hold square matrices, got shape {covs.shape}")
    for cov in covs.reshape(-1, covs.shape[-1], covs.shape[-1]):
        if not np.allclose(cov, cov.T, rtol=1e-10, atol=1e-300):
            raise ValueError(f"{name}: {field} is not symmetric")
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise ValueError(f"{name}: {field} is not positive definite") from None
