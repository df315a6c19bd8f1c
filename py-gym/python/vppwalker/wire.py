"""Protocol v2 of the VppWalker Zenoh bridge (``zenoh-bridge/PROTOCOL.md``), in numpy only.

A message is a 20-byte header (magic ``b"VPPB"``, version u8, kind u8, flags u16 = 0, seq u64,
field count u32) and named fields (name length u8, name, dtype u8, ndim u8, dims u32 x ndim,
little-endian data). This module imports nothing but numpy, so any Python with numpy can
decode the bridge's messages (copy the file if the extension is not installed).

>>> b = encode(KIND["StepRequest"], 5, {"session": np.zeros(16, np.uint8), "actions": np.zeros((2, 3), np.float32)})
>>> m = decode(b)
>>> m.kind == KIND["StepRequest"], m.seq, m.fields["actions"].shape
(True, 5, (2, 3))
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

MAGIC = b"VPPB"
VERSION = 2
HEADER = struct.Struct("<4sBBHQI")
MAX_MESSAGE = 64 << 20
MAX_FIELDS = 256
MAX_NDIM = 4

KIND = {
    "InfoRequest": 1, "InfoReply": 2, "ResetRequest": 3, "ResetReply": 4, "StepRequest": 5,
    "StepReply": 6, "EvalRequest": 7, "EvalReply": 8, "Chunk": 9, "Episode": 10, "Ack": 11,
    "MeasureRequest": 12, "MeasureReply": 13, "Error": 127,
}
KIND_NAME = {v: k for k, v in KIND.items()}
ERROR_CODE = {1: "malformed", 2: "version", 3: "wrong_kind", 4: "bad_request", 5: "env",
              6: "no_session", 7: "internal", 8: "forbidden", 9: "limit"}

_DTYPES: dict[int, np.dtype[Any]] = {1: np.dtype("<f4"), 2: np.dtype("<f8"), 3: np.dtype("u1"), 4: np.dtype("<u4"),
           5: np.dtype("<u8"), 6: np.dtype("<i8")}
_CODES = {np.dtype(np.float32): 1, np.dtype(np.float64): 2, np.dtype(np.uint8): 3,
          np.dtype(np.bool_): 3, np.dtype(np.uint32): 4, np.dtype(np.uint64): 5,
          np.dtype(np.int64): 6}
_STR = 7


class WireError(ValueError):
    """Bytes that are not a valid message of this protocol version."""


@dataclass
class Message:
    """A decoded message: ``kind`` (int, see ``KIND``), ``seq`` and ``fields`` (name ->
    numpy array, or str for text)."""

    kind: int
    seq: int
    fields: dict[str, Any] = field(default_factory=dict)

    @property
    def kind_name(self) -> str:
        return KIND_NAME.get(self.kind, str(self.kind))


def encode(kind: int, seq: int, fields: Mapping[str, Any]) -> bytes:
    """Encode fields (numpy arrays/scalars of the supported dtypes, or str)."""
    parts = [HEADER.pack(MAGIC, VERSION, kind, 0, seq, len(fields))]
    for name, value in fields.items():
        nb = name.encode("ascii")
        if isinstance(value, str):
            data = value.encode("utf-8")
            parts += [bytes([len(nb)]), nb, bytes([_STR, 1]), struct.pack("<I", len(data)), data]
            continue
        arr = np.asarray(value)
        code = _CODES.get(arr.dtype)
        if code is None:
            raise WireError(f"field {name!r}: dtype {arr.dtype} is not supported")
        arr = arr.astype(_DTYPES[code], copy=False)
        parts += [bytes([len(nb)]), nb, bytes([code, arr.ndim]),
                  struct.pack(f"<{arr.ndim}I", *arr.shape), np.ascontiguousarray(arr).tobytes()]
    return b"".join(parts)


def decode(b: bytes | bytearray | memoryview) -> Message:
    """Decode exactly one message; raises ``WireError`` (never anything else) on bad input."""
    b = bytes(b)
    if len(b) > MAX_MESSAGE:
        raise WireError(f"message of {len(b)} bytes exceeds {MAX_MESSAGE}")
    if len(b) < HEADER.size:
        raise WireError(f"truncated header: {len(b)} of {HEADER.size} bytes")
    magic, version, kind, flags, seq, n = HEADER.unpack_from(b)
    if magic != MAGIC:
        raise WireError(f"bad magic {magic!r}")
    if version != VERSION:
        raise WireError(f"protocol version {version}, this client speaks {VERSION}")
    if kind not in KIND_NAME or flags != 0 or n > MAX_FIELDS:
        raise WireError(f"bad header (kind {kind}, flags {flags}, {n} fields)")
    pos = HEADER.size
    out: dict[str, Any] = {}

    def take(k: int) -> bytes:
        nonlocal pos
        if pos + k > len(b):
            raise WireError(f"truncated at byte {pos}: need {k}, have {len(b) - pos}")
        s = b[pos:pos + k]
        pos += k
        return s

    for i in range(n):
        name = take(take(1)[0]).decode("ascii", errors="replace")
        code, ndim = take(2)
        if ndim > MAX_NDIM:
            raise WireError(f"field {i} ({name!r}): {ndim} dimensions")
        shape = struct.unpack(f"<{ndim}I", take(4 * ndim))
        if code == _STR:
            if ndim != 1:
                raise WireError(f"field {i} ({name!r}): text with {ndim} dimensions")
            try:
                out[name] = take(shape[0]).decode("utf-8")
            except UnicodeDecodeError as e:
                raise WireError(f"field {i} ({name!r}): {e}") from None
            continue
        dt = _DTYPES.get(code)
        if dt is None:
            raise WireError(f"field {i} ({name!r}): dtype {code}")
        count = math.prod(shape)  # Python ints: no overflow
        if count * dt.itemsize > MAX_MESSAGE:
            raise WireError(f"field {i} ({name!r}): shape {shape} too large")
        arr = np.frombuffer(take(count * dt.itemsize), dtype=dt).reshape(shape)
        out[name] = arr[()] if ndim == 0 else arr
    if pos != len(b):
        raise WireError(f"{len(b) - pos} trailing bytes")
    return Message(kind, seq, out)
