"""Each native binary exports exactly the FMI functions and needs only the C runtime and libm.

Read from the files themselves, for every shipped platform: linux64 (ELF, glibc symbol
versions at most 2.17), win64 (PE, KERNEL32 and the Universal C Runtime), darwin64 (a universal
Mach-O with x86_64 and arm64 slices, importing libSystem only). macOS binaries are built and
checked here, not run (no macOS on this machine).
"""

from __future__ import annotations

import zipfile

import pytest

from remus_cosim.fmus.build import elf_version_needs
from remus_cosim.fmus.native.build import ALL_PLATFORMS, build_native_fmu, native_models
from remus_cosim.fmus.native.macho import fat_slices

from .binary_tables import elf_tables, macho_tables, pe_tables

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep",
    "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus"}
WINDOWS_RUNTIME = ("KERNEL32.dll", "api-ms-win-crt-")


@pytest.fixture(scope="module")
def all_platforms(tmp_path_factory):
    out = tmp_path_factory.mktemp("platforms")
    return {m: build_native_fmu(m, out, platforms=ALL_PLATFORMS) for m in native_models()}


@pytest.mark.parametrize("model", native_models())
def test_every_binary_exports_the_fmi_functions_and_needs_only_the_c_runtime(
        all_platforms, model, tmp_path):
    with zipfile.ZipFile(all_platforms[model]) as z:
        names = set(z.namelist())
        assert {f"binaries/{p}/{model}{s}" for p, s in
                (("linux64", ".so"), ("win64", ".dll"), ("darwin64", ".dylib"))} <= names
        for p, s in (("linux64", ".so"), ("win64", ".dll")):
            (tmp_path / f"{model}{s}").write_bytes(z.read(f"binaries/{p}/{model}{s}"))
        elf = z.read(f"binaries/linux64/{model}.so")
        dylib = z.read(f"binaries/darwin64/{model}.dylib")
    exported, needed = elf_tables(tmp_path / f"{model}.so")
    assert exported == FMI2_FUNCTIONS and needed <= {"libc.so.6", "libm.so.6"}
    needs = elf_version_needs(elf)
    assert set(needs) == {"GLIBC"} and tuple(map(int, needs["GLIBC"].split("."))) <= (2, 17)

    exported, dlls = pe_tables(tmp_path / f"{model}.dll")
    assert exported == FMI2_FUNCTIONS
    assert dlls and all(d.startswith(WINDOWS_RUNTIME) for d in dlls), dlls

    slices = fat_slices(dylib)
    assert [a for a, _ in slices] == ["x86_64", "arm64"]
    for _arch, thin in slices:
        exported, libs = macho_tables(thin)
        assert exported == FMI2_FUNCTIONS and libs == {"/usr/lib/libSystem.B.dylib"}
