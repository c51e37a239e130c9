"""Checks of an HDF5 file's superblock before HDF5 opens it.

HDF5 can wait forever on a file cut inside its superblock or with damaged superblock fields
(found by `tests/test_fuzz.py`); metadata further in carries checksums that HDF5 verifies
itself. gelatina writes superblock version 3 (``libver="latest"``): its fields are checked
here against the file's size and against its own checksum (Bob Jenkins' lookup3, as HDF5
computes it), so a cut or damaged file is reported instead of opened.
"""

from __future__ import annotations

import os
from pathlib import Path

from gelatina.errors import RecordingError

__all__ = ["HDF5_SIGNATURE", "check_superblock", "clear_write_flags", "lookup3"]

#: HDF5 file signature, at offset 0 of the files gelatina writes.
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: Superblock versions with checksums (what ``libver="latest"`` writes).
CHECKSUMMED_VERSIONS = (2, 3)
#: The older versions other writers use by default (h5py without ``libver``).
OLD_VERSIONS = (0, 1)
MASK = 0xFFFFFFFF
#: Offset of the superblock's file consistency flags (versions 2 and 3): set while a writer
#: has the file open, left set by a writer that was killed.
CONSISTENCY_FLAGS_AT = 11


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & MASK


def _mix(a: int, b: int, c: int) -> tuple[int, int, int]:
    """lookup3's mix of three 32-bit words: (shift of x, rotation) applied in turn to a, b, c."""
    for rot_a, rot_b, rot_c in ((4, 6, 8), (16, 19, 4)):
        a = (a - c) & MASK ^ _rot(c, rot_a)
        c = (c + b) & MASK
        b = (b - a) & MASK ^ _rot(a, rot_b)
        a = (a + c) & MASK
        c = (c - b) & MASK ^ _rot(b, rot_c)
        b = (b + a) & MASK
    return a, b, c


def _final(a: int, b: int, c: int) -> int:
    """lookup3's final mix; the hash is c."""
    for rot_c, rot_a, rot_b in ((14, 11, 25), (16, 4, 14)):
        c = ((c ^ b) - _rot(b, rot_c)) & MASK
        a = ((a ^ c) - _rot(c, rot_a)) & MASK
        b = ((b ^ a) - _rot(a, rot_b)) & MASK
    return ((c ^ b) - _rot(b, 24)) & MASK


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle`` of `data` (HDF5's metadata checksum)."""
    length = len(data)
    a = b = c = (0xDEADBEEF + length + initval) & MASK
    i = 0
    while length > 12:
        a = (a + int.from_bytes(data[i : i + 4], "little")) & MASK
        b = (b + int.from_bytes(data[i + 4 : i + 8], "little")) & MASK
        c = (c + int.from_bytes(data[i + 8 : i + 12], "little")) & MASK
        a, b, c = _mix(a, b, c)
        length -= 12
        i += 12
    if length == 0:
        return c
    tail = data[i : i + length] + bytes(12 - length)
    a = (a + int.from_bytes(tail[0:4], "little")) & MASK
    b = (b + int.from_bytes(tail[4:8], "little")) & MASK
    c = (c + int.from_bytes(tail[8:12], "little")) & MASK
    return _final(a, b, c)


def _check_old_superblock(path: Path, head: bytes, version: int) -> None:
    """Superblock versions 0 and 1 (other HDF5 writers' default; no checksum): its length and
    end-of-file address against the file's size."""
    damaged = f"{path}: the recording is truncated or damaged"
    if len(head) < 16 or head[13] not in (4, 8):
        raise RecordingError(f"{damaged} (incomplete HDF5 superblock)")
    offset_size = head[13]
    # Fixed fields (24 bytes; version 1 adds 4), four addresses, the root group's entry.
    start = 24 if version == 0 else 28
    length = start + 4 * offset_size + 2 * offset_size + 24
    size = path.stat().st_size
    with path.open("rb") as f:
        block = f.read(length)
    if len(block) < length:
        raise RecordingError(f"{damaged} (incomplete HDF5 superblock)")
    eof_at = start + 2 * offset_size
    eof = int.from_bytes(block[eof_at : eof_at + offset_size], "little")
    if size < eof:
        raise RecordingError(f"{damaged} ({size} bytes of the {eof} it should hold)")


def check_superblock(path: Path) -> None:
    """Raises :class:`RecordingError` for a file whose superblock is cut or damaged, or whose
    end-of-file address lies past its size. Files of other writers (superblock versions 0 and
    1, without a checksum) get the length checks only."""
    with path.open("rb") as f:
        head = f.read(64)
    if not head.startswith(HDF5_SIGNATURE):
        return  # not HDF5 at all: the caller says so
    damaged = f"{path}: the recording is truncated or damaged"
    if len(head) < 12:
        raise RecordingError(f"{damaged} (incomplete HDF5 superblock)")
    version = head[8]
    if version in OLD_VERSIONS:
        _check_old_superblock(path, head, version)
        return
    if version not in CHECKSUMMED_VERSIONS:
        raise RecordingError(f"{damaged} (unknown HDF5 superblock version {version})")
    offset_size = head[9]
    if offset_size not in (4, 8):
        raise RecordingError(f"{damaged} (superblock offset size {offset_size})")
    # Signature, 4 one-byte fields, base, extension, end-of-file and root addresses, checksum.
    end = 12 + 4 * offset_size
    if len(head) < end + 4:
        raise RecordingError(f"{damaged} (incomplete HDF5 superblock)")
    if lookup3(head[:end]) != int.from_bytes(head[end : end + 4], "little"):
        raise RecordingError(f"{damaged} (the HDF5 superblock's checksum does not match)")
    eof_at = 12 + 2 * offset_size
    eof = int.from_bytes(head[eof_at : eof_at + offset_size], "little")
    size = path.stat().st_size
    if size < eof:
        raise RecordingError(f"{damaged} ({size} bytes of the {eof} it should hold)")


def clear_write_flags(path: Path) -> bool:
    """Clears the superblock's file consistency flags that a killed writer leaves set (HDF5
    then refuses to open the file for writing: "file is already open for write"), and writes
    the superblock's checksum again: what HDF5's own ``h5clear -s`` does. The caller holds the
    recording's lock (no writer has it open). Returns whether the flags were set."""
    check_superblock(path)
    with path.open("r+b") as f:
        head = f.read(64)
        if not head.startswith(HDF5_SIGNATURE) or head[8] not in CHECKSUMMED_VERSIONS:
            return False
        if head[CONSISTENCY_FLAGS_AT] == 0:
            return False
        end = 12 + 4 * head[9]
        block = bytearray(head[:end])
        block[CONSISTENCY_FLAGS_AT] = 0
        f.seek(CONSISTENCY_FLAGS_AT)
        f.write(b"\x00")
        f.seek(end)
        f.write(lookup3(bytes(block)).to_bytes(4, "little"))
        f.flush()
        os.fsync(f.fileno())
    return True
