"""Reading the members of a model file as untrusted bytes: every size is bounded before it is read.

A model file may come from anyone, so it is read like network input. A zip member declares its size, an
``.npy`` header declares its array's shape, and JSON can nest or spell a number with any number of
digits; each claim is checked against a documented bound before memory is spent on it, and a claim past
the bound is one ``ValueError`` that names the file and the field. What is bounded, and why:

* the number of members and each member's declared size (:data:`MEMBER_LIMITS`); a member is read
  with a cap, so a declared size cannot be exceeded either (``zipfile`` stops at it and checks the CRC);
* ``data.json``: at most :data:`MAX_JSON_CONTAINERS` lists and objects, nesting
  :data:`MAX_JSON_DEPTH` deep, numbers of at most :data:`MAX_NUMBER_CHARS` characters;
* ``arrays.npz``: at most :data:`MAX_ARRAYS` arrays, numeric dtypes only (never a pickle), and shapes
  the model's dimension D (the length of ``init_mean``) allows: at most
  ``MAX_POPULATION · D²`` elements per array and :func:`array_budget` bytes in all. The writer stores
  ``arrays.npz`` uncompressed in the zip (its arrays are compressed inside it), so the reader reaches
  each array's header without inflating anything else; an ``arrays.npz`` compressed in the zip (files
  of older versions) must be inflated whole and is accepted up to :data:`MAX_DEFLATED_ARRAYS_BYTES`.
"""

from __future__ import annotations

import io
import json
import math
import re
import tokenize
import zipfile
import zlib
from collections.abc import Iterator
from typing import IO, Any

import numpy as np

from dreps_gym.limits import MAX_DIM, MAX_POPULATION

MiB = 1 << 20
#: Largest declared (uncompressed) size of each member a model file may have.
MEMBER_LIMITS = {
    "version.txt": 4096,
    "system_info.txt": 256 * 1024,
    "data.json": 4 * MiB,
    "arrays.npz": 1024 * MiB,
}
#: Compression methods ``zipfile`` reads.
_METHODS = frozenset({zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA})
#: Members a model file may have in all (it writes four).
MAX_MEMBERS = 16
#: ``arrays.npz`` compressed in the zip must be inflated whole to reach its directory: this much at most.
MAX_DEFLATED_ARRAYS_BYTES = 64 * MiB
#: Arrays in ``arrays.npz``; axes per array.
MAX_ARRAYS = 4096
MAX_AXES = 4
#: ``data.json``: lists and objects in all, how deep they nest, characters of one number.
MAX_JSON_CONTAINERS = 100_000
MAX_JSON_DEPTH = 32
MAX_NUMBER_CHARS = 100


def array_budget(dim: int) -> int:
    """Bytes all arrays of a model of dimension ``dim`` may hold together: four arrays of the largest
    shape an array may have (``MAX_POPULATION · D²`` float64), and never more than ``arrays.npz``'s
    bound. A D = 2 model is refused past 12.8 MB, whatever its file claims."""
    return min(MEMBER_LIMITS["arrays.npz"], 4 * 8 * MAX_POPULATION * dim * dim)


def check_array_sizes(sizes: Iterator[tuple[str, tuple[int, ...], int]], dim: int, name: str) -> None:
    """``(key, shape, itemsize)`` of every array within what dimension ``dim`` allows (see above): the
    reader checks a file's headers with it, the writer what it is about to save."""
    per_array, budget, total = MAX_POPULATION * dim * dim, array_budget(dim), 0
    for key, shape, itemsize in sizes:
        elements = math.prod(shape)
        total += elements * itemsize
        if elements > per_array or total > budget:
            raise ValueError(
                f"{name}: arrays.npz: {key}: declares shape {shape} ({elements:,} elements); a model of "
                f"dimension {dim} holds at most {per_array:,} per array and {budget:,} bytes in all"
            )


# ---------------------------------------------------------------------------------------------- members
def check_members(archive: zipfile.ZipFile, name: str) -> None:
    """Few members, each at most once, none encrypted, none declaring more than its bound."""
    infos = archive.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ValueError(f"{name}: holds {len(infos):,} members; a model file has at most {MAX_MEMBERS}")
    names = [info.filename for info in infos]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{name}: {twice[0]}: the member appears more than once")
    for info in infos:
        if info.flag_bits & 0x1:
            raise ValueError(f"{name}: {info.filename}: encrypted members are not supported")
        if info.compress_type not in _METHODS:
            raise ValueError(
                f"{name}: {info.filename}: compression method {info.compress_type} is not supported "
                "(stored, deflate, bzip2 or lzma); re-save the model with dreps-gym"
            )
        limit = MEMBER_LIMITS.get(info.filename)
        if limit is not None and info.file_size > limit:
            raise ValueError(
                f"{name}: {info.filename}: declares {info.file_size:,} bytes; a model file's "
                f"{info.filename} holds at most {limit:,}"
            )


def read_member(archive: zipfile.ZipFile, member: str, name: str) -> bytes:
    """A member's bytes, never more than its bound (``zipfile`` also stops at the declared size)."""
    limit = MEMBER_LIMITS[member]
    with archive.open(member) as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{name}: {member}: holds more than {limit:,} bytes")
    return data


# ---------------------------------------------------------------------------------------------- JSON
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"')
_TOKEN = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"|[\[\]{}:,]')
_OPEN = np.zeros(256, dtype=np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


class _LongNumberError(Exception):
    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text


def _number(kind: type) -> Any:
    def parse(text: str) -> Any:
        if len(text) > MAX_NUMBER_CHARS:
            raise _LongNumberError(text)
        return kind(text)

    return parse


def read_json(raw: bytes, name: str, member: str = "data.json") -> Any:
    """Parse ``raw`` after bounding its structure; a flaw names the file, the member and the field."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{name}: {member}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    structure = np.frombuffer(_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    steps = _OPEN[structure]
    if steps.size and int(np.cumsum(steps, dtype=np.int64).max()) > MAX_JSON_DEPTH:
        raise ValueError(
            f"{name}: {member}: {_path(text, depth=MAX_JSON_DEPTH)}: nested deeper than "
            f"{MAX_JSON_DEPTH} levels"
        )
    containers = int(np.count_nonzero(steps > 0))
    if containers > MAX_JSON_CONTAINERS:
        raise ValueError(
            f"{name}: {member}: holds {containers:,} lists and objects; at most {MAX_JSON_CONTAINERS:,}"
        )
    try:
        return json.loads(text, parse_int=_number(int), parse_float=_number(float))
    except _LongNumberError as err:
        raise ValueError(
            f"{name}: {member}: {_path(text, offset=text.find(err.text))}: a number written with "
            f"{len(err.text):,} characters; at most {MAX_NUMBER_CHARS}"
        ) from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{name} is a corrupted dreps-gym model file: {member}: not JSON ({err})") from None


def _path(text: str, offset: int | None = None, depth: int | None = None) -> str:
    """The dotted key path at ``offset`` of the JSON ``text``, or where it first nests past ``depth``."""
    stack: list[list[Any]] = []  # [is_object, key or index]
    last = ""
    for match in _TOKEN.finditer(text, 0, len(text) if offset is None else offset):
        token = match.group()
        if token in "{[":
            if depth is not None and len(stack) >= depth:
                break
            stack.append([token == "{", "" if token == "{" else 0])
        elif token in "}]":
            if stack:
                stack.pop()
        elif token == ",":
            if stack and not stack[-1][0]:
                stack[-1][1] += 1
        elif token == ":":
            if stack and stack[-1][0]:
                stack[-1][1] = json.loads(last) if len(last) < 200 else last[:40]
        else:
            last = token
    return _dotted(entry[1] for entry in stack) or "(top level)"


def _dotted(keys: Iterator[Any]) -> str:
    text = ""
    for key in keys:
        text += f"[{key}]" if isinstance(key, int) else f"{'.' if text else ''}{key}"
    return text


# ---------------------------------------------------------------------------------------------- arrays
class _Slice(io.RawIOBase):
    """A read-only, seekable view of ``size`` bytes at ``start`` of ``handle`` (a stored member)."""

    def __init__(self, handle: IO[bytes], start: int, size: int) -> None:
        super().__init__()
        self._handle, self._start, self._size, self._position = handle, start, size, 0

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._position

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        base = {io.SEEK_SET: 0, io.SEEK_CUR: self._position, io.SEEK_END: self._size}[whence]
        self._position = min(max(base + offset, 0), self._size)
        return self._position

    def readinto(self, buffer: Any) -> int:
        count = min(len(buffer), self._size - self._position)
        if count <= 0:
            return 0
        self._handle.seek(self._start + self._position)
        data = self._handle.read(count)
        buffer[: len(data)] = data
        self._position += len(data)
        return len(data)


def npz_view(archive: zipfile.ZipFile, handle: IO[bytes], name: str) -> IO[bytes]:
    """``arrays.npz`` as a seekable file: a view into the model file when stored, else inflated (capped)."""
    info = archive.getinfo("arrays.npz")
    if info.compress_type == zipfile.ZIP_STORED:
        handle.seek(info.header_offset)
        local = handle.read(30)
        if len(local) < 30 or local[:4] != b"PK\x03\x04":
            raise ValueError(f"{name}: arrays.npz: its local header is damaged")
        start = info.header_offset + 30 + int.from_bytes(local[26:28], "little")
        start += int.from_bytes(local[28:30], "little")
        return io.BufferedReader(_Slice(handle, start, info.file_size))
    if info.file_size > MAX_DEFLATED_ARRAYS_BYTES:
        raise ValueError(
            f"{name}: arrays.npz: compressed in the zip and declares {info.file_size:,} bytes; such a "
            f"member is inflated whole, so at most {MAX_DEFLATED_ARRAYS_BYTES:,} (re-save the model)"
        )
    return io.BytesIO(read_member(archive, "arrays.npz", name))


def read_arrays(npz: IO[bytes], name: str) -> dict[str, np.ndarray]:
    """Every array of ``arrays.npz``, each header checked against the model's dimension before reading."""
    try:
        return _read_npz(npz, name)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as err:
        raise ValueError(f"{name} is a corrupted dreps-gym model file: arrays.npz: {err}") from None


def _read_npz(npz: IO[bytes], name: str) -> dict[str, np.ndarray]:
    with zipfile.ZipFile(npz) as inner:
        infos = inner.infolist()
        if len(infos) > MAX_ARRAYS:
            raise ValueError(f"{name}: arrays.npz: holds {len(infos):,} arrays; at most {MAX_ARRAYS:,}")
        headers = {_key(info, name): (info, _header(inner, info, name)) for info in infos}
        if len(headers) != len(infos):
            raise ValueError(f"{name}: arrays.npz: an array name appears more than once")
        dim = _dimension(headers, name)
        check_array_sizes(((key, h[0], h[2].itemsize) for key, (_, h) in headers.items()), dim, name)
        for key, (info, (shape, _, dtype, offset)) in headers.items():
            if info.file_size != offset + math.prod(shape) * dtype.itemsize:
                raise ValueError(
                    f"{name}: arrays.npz: {key}: its header (shape {shape}, {dtype}) disagrees with its size"
                )
        return {key: _read(inner, info, header, key, name) for key, (info, header) in headers.items()}


def _key(info: zipfile.ZipInfo, name: str) -> str:
    if not info.filename.endswith(".npy"):
        raise ValueError(f"{name}: arrays.npz: {info.filename}: not an .npy array")
    if info.flag_bits & 0x1:
        raise ValueError(f"{name}: arrays.npz: {info.filename}: encrypted members are not supported")
    return info.filename[: -len(".npy")]


Header = tuple[tuple[int, ...], bool, np.dtype, int]  # shape, Fortran order, dtype, header length


def _header(inner: zipfile.ZipFile, info: zipfile.ZipInfo, name: str) -> Header:
    """An array's declared shape and dtype, read from its ``.npy`` header alone."""
    key = info.filename[: -len(".npy")]
    field = f"{name}: arrays.npz: {key}"
    with inner.open(info) as handle:
        try:
            version = np.lib.format.read_magic(handle)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(handle)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(handle)
            else:
                raise ValueError(f"npy format version {version} is not read")
        except (ValueError, TypeError, SyntaxError, tokenize.TokenError, RecursionError, MemoryError) as err:
            # numpy tokenizes a version-1/2 header: an unclosed bracket is a TokenError, not a ValueError
            raise ValueError(f"{field}: bad .npy header: {' '.join(str(err).split())[:200]}") from None
        offset = handle.tell()
    if dtype.hasobject:
        raise ValueError(f"{field}: holds Python objects (a pickle), which a model file never loads")
    if dtype.kind not in "biuf" or dtype.names is not None or dtype.shape != ():
        raise ValueError(f"{field}: must be a numeric array, got dtype {dtype}")
    if len(shape) > MAX_AXES or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise ValueError(f"{field}: declares shape {shape}; at most {MAX_AXES} non-negative axes")
    return tuple(shape), bool(fortran), dtype, offset


def _dimension(headers: dict[str, tuple[zipfile.ZipInfo, Header]], name: str) -> int:
    """D, the length of ``init_mean``: what every other array's size is judged by."""
    if "init_mean" not in headers:
        raise ValueError(f"{name} is a corrupted dreps-gym model file: arrays.npz lacks 'init_mean'")
    shape = headers["init_mean"][1][0]
    if len(shape) != 1 or not 1 <= shape[0] <= MAX_DIM:
        raise ValueError(
            f"{name}: arrays.npz: init_mean: declares shape {shape}; a model has 1 to {MAX_DIM:,} parameters"
        )
    return shape[0]


def _read(inner: zipfile.ZipFile, info: zipfile.ZipInfo, header: Header, key: str, name: str) -> np.ndarray:
    shape, fortran, dtype, offset = header
    size = math.prod(shape) * dtype.itemsize
    buffer = bytearray(size)
    with inner.open(info) as handle:
        handle.read(offset)
        view, filled = memoryview(buffer), 0
        while filled < size:
            count = handle.readinto(view[filled:])  # type: ignore[attr-defined]
            if not count:
                raise ValueError(f"{name}: arrays.npz: {key}: truncated ({filled:,} of {size:,} bytes)")
            filled += count
        handle.read(1)  # reach the end: zipfile checks the CRC there
    return np.frombuffer(buffer, dtype=dtype).reshape(shape, order="F" if fortran else "C")
