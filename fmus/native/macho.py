"""Universal ("fat") Mach-O files: one macOS binary holding several architectures' slices.

zig builds one architecture per dylib; FMI 2.0 has one macOS folder (darwin64) for Intel and
Apple-silicon Macs, so the two slices are joined here. Format (Apple's <mach-o/fat.h>): a
big-endian header (magic 0xcafebabe, number of slices), one (cputype, cpusubtype, offset, size,
align) record per slice, then each slice at an offset aligned to 2**align (2**14: the page size
of arm64 macOS, also fine for x86_64).
"""

from __future__ import annotations

import struct

FAT_MAGIC = 0xCAFEBABE
MH_MAGIC_64 = 0xFEEDFACF
ALIGN = 14
CPU_NAMES = {0x01000007: "x86_64", 0x0100000C: "arm64"}


def thin_cpu(data: bytes) -> tuple[int, int]:
    """(cputype, cpusubtype) of a thin 64-bit little-endian Mach-O file."""
    magic, cputype, cpusubtype = struct.unpack_from("<III", data, 0)
    if magic != MH_MAGIC_64:
        raise ValueError(f"not a 64-bit Mach-O file (magic {magic:#x})")
    return cputype, cpusubtype


def universal_macho(slices: list[bytes]) -> bytes:
    """One fat Mach-O of ``slices`` (thin 64-bit Mach-O files), in their order."""
    header_size = 8 + 20 * len(slices)
    records, body = [], b""
    offset = header_size
    for data in slices:
        cputype, cpusubtype = thin_cpu(data)
        offset = -(-offset // (1 << ALIGN)) * (1 << ALIGN)
        records.append(struct.pack(">iiIII", cputype, cpusubtype, offset, len(data), ALIGN))
        body += b"\0" * (offset - header_size - len(body)) + data
        offset += len(data)
    return struct.pack(">II", FAT_MAGIC, len(slices)) + b"".join(records) + body


def fat_slices(data: bytes) -> list[tuple[str, bytes]]:
    """(architecture name, thin file) of every slice of a fat Mach-O (a thin one: itself)."""
    magic = struct.unpack_from(">I", data, 0)[0]
    if magic != FAT_MAGIC:
        cputype, _ = thin_cpu(data)
        return [(CPU_NAMES.get(cputype, hex(cputype)), data)]
    n = struct.unpack_from(">I", data, 4)[0]
    out = []
    for k in range(n):
        cputype, _sub, offset, size, _align = struct.unpack_from(">iiIII", data, 8 + 20 * k)
        out.append((CPU_NAMES.get(cputype & 0xFFFFFFFF, hex(cputype)), data[offset:offset + size]))
    return out
