"""A trial's log file: the .npz np.savez would write, built in memory and written whole or not at all.

A trial ends in one of these calls, so the archive is built directly (zipfile's per-member Python
cost a trial as much as the rest of its end) and written under a temporary name by
ovruf.util.atomic, so that a full disk or a kill never leaves half a log.
"""

from __future__ import annotations

import binascii
import io
import struct
from pathlib import Path

import numpy as np

from ovruf.util.atomic import atomic_path


def write_log(path: Path, log: dict) -> None:
    """log's arrays as `path` (.npz), whole or absent; a full disk is a UserError naming the log."""
    data = npz_bytes(log)
    with atomic_path(path, "trial log") as tmp, open(tmp, "wb") as f:
        f.write(data)


_LOCAL = struct.Struct("<IHHHHHIIIHH")
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")
_END = struct.Struct("<IHHHHIIH")
_DOS_DATE = 0x21  # 1980-01-01, 00:00: the same bytes for the same arrays


def npz_bytes(arrays: dict) -> bytes:
    """The .npz archive np.savez would write of arrays (a stored zip of one .npy per key), built
    directly: zipfile's per-member Python cost a trial as much as the rest of its end. np.load reads
    it as it reads np.savez's; members of 4 GiB or more, or more than 65535 of them, go through
    np.savez (ZIP64)."""
    parts, central, offset = [], [], 0
    for key, value in arrays.items():
        head, data = _npy(np.asanyarray(value))
        name = f"{key}.npy".encode()
        size = len(head) + data.nbytes
        flags = 0 if name.isascii() else 0x800  # UTF-8 names
        if size >= 0xFFFFFFFF or offset + size >= 0xFFFFFFFF or len(central) >= 0xFFFF:
            return _savez(arrays)
        crc = binascii.crc32(data, binascii.crc32(head))
        header = _LOCAL.pack(0x04034B50, 20, flags, 0, 0, _DOS_DATE, crc, size, size, len(name), 0)
        central.append(_CENTRAL.pack(0x02014B50, 0x0314, 20, flags, 0, 0, _DOS_DATE, crc, size, size,
                                     len(name), 0, 0, 0, 0, 0o100600 << 16, offset) + name)
        parts += (header, name, head, data)
        offset += len(header) + len(name) + size
    directory = b"".join(central)
    end = _END.pack(0x06054B50, 0, 0, len(central), len(central), len(directory), offset, 0)
    return b"".join((*parts, directory, end))


_NPY_MAGIC = b"\x93NUMPY\x01\x00"
_NO_DATA = memoryview(b"")


def _npy(a: np.ndarray) -> tuple[bytes, memoryview]:
    """a as a .npy file, (header, data): for a C-contiguous array of a plain dtype, numpy.lib.format's
    version 1.0 header (its dict, padded as write_array pads it to 64 bytes) and the array's own
    buffer; anything else (Fortran order, objects, a header past 64 KiB) as write_array's bytes."""
    if a.flags.c_contiguous and not a.dtype.hasobject:
        d = np.lib.format.header_data_from_array_1_0(a)
        text = f"{{'descr': {d['descr']!r}, 'fortran_order': False, 'shape': {d['shape']!r}, }}"
        hlen = len(text) + 1
        padlen = 64 - (len(_NPY_MAGIC) + 2 + hlen) % 64
        if hlen + padlen < 0xFFFF and text.isascii():
            header = (_NPY_MAGIC + struct.pack("<H", hlen + padlen) + text.encode() + b" " * padlen + b"\n")
            return header, memoryview(a).cast("B") if a.size else _NO_DATA
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=True)
    return buf.getvalue(), _NO_DATA


def _savez(arrays: dict) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()
