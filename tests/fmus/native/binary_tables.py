"""What a shared library exports and what it needs, read from the file (ELF, PE, Mach-O).

ELF and PE go through binutils (readelf, objdump: Debian's objdump reads PE32+ too); Mach-O
through the few load commands that matter here (LC_SYMTAB, LC_LOAD_DYLIB), since binutils does
not read it.
"""

from __future__ import annotations

import re
import struct
import subprocess
from pathlib import Path

LC_SYMTAB, LC_LOAD_DYLIB = 0x2, 0xC
N_EXT, N_TYPE, N_SECT = 0x01, 0x0E, 0x0E
# the linker's own symbols in every dylib (its header, the DSO handle), not the code's
MACHO_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}


def elf_tables(path: Path) -> tuple[set[str], set[str]]:
    """(exported function names, NEEDED libraries) of an ELF shared object."""
    syms = subprocess.run(["readelf", "--dyn-syms", "-W", str(path)], capture_output=True,
                          text=True, check=True).stdout
    exported = {f[7].split("@")[0] for f in (ln.split() for ln in syms.splitlines())
                if len(f) >= 8 and f[3] == "FUNC" and f[4] == "GLOBAL" and f[6] != "UND"}
    dyn = subprocess.run(["readelf", "-d", "-W", str(path)], capture_output=True, text=True,
                         check=True).stdout
    return exported, set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dyn))


def pe_tables(path: Path) -> tuple[set[str], set[str]]:
    """(exported names, imported DLLs) of a PE32+ DLL."""
    out = subprocess.run(["objdump", "-p", str(path)], capture_output=True, text=True,
                         check=True).stdout
    exports, in_names = set(), False
    for ln in out.splitlines():
        if ln.startswith("[Ordinal/Name Pointer] Table"):
            in_names = True
            continue
        if in_names:
            m = re.match(r"\s+\[\s*\d+\]\s+(\S+)", ln)
            if m:
                exports.add(m.group(1))
            elif ln.strip() == "" and exports:
                in_names = False
    return exports, set(re.findall(r"DLL Name: (\S+)", out))


def macho_tables(data: bytes) -> tuple[set[str], set[str]]:
    """(exported names without the leading underscore, LC_LOAD_DYLIB paths) of a thin Mach-O."""
    ncmds = struct.unpack_from("<I", data, 16)[0]
    off, exported, dylibs = 32, set(), set()
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, off)
        if cmd == LC_SYMTAB:
            symoff, nsyms, stroff, _strsize = struct.unpack_from("<IIII", data, off + 8)
            for k in range(nsyms):
                strx, ntype, _sect, _desc, _value = struct.unpack_from("<IBBHQ", data,
                                                                       symoff + 16 * k)
                if ntype & N_EXT and ntype & N_TYPE == N_SECT:
                    end = data.index(b"\0", stroff + strx)
                    exported.add(data[stroff + strx:end].decode().removeprefix("_"))
        elif cmd == LC_LOAD_DYLIB:
            name_off = struct.unpack_from("<I", data, off + 8)[0]
            end = data.index(b"\0", off + name_off)
            dylibs.add(data[off + name_off:end].decode())
        off += size
    return exported - MACHO_LINKER_SYMBOLS, dylibs
