"""pythonfmu 0.7.0's use after free at process exit, and the builder's patch for it.

docs/interop.md ("Crash at exit") has the analysis: the static destructor of the
runtime's global shared_ptr<PyState> frees its control block in exit()'s handlers,
then the library's destructor function finalizePythonInterpreter() decrements the
count inside the freed block (glibc's free-list link): "corrupted double-linked
list" later. fmus.build makes that function return at once. valgrind shows the
invalid access deterministically, every run, where the crash itself is rare.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest

from remus_cosim.fmus.build import PYTHONFMU_DIR, BuildError, build_fmu, patch_exit_use_after_free

pytestmark = pytest.mark.fmu

RUNTIME = PYTHONFMU_DIR / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"

# one FMU instance through its whole life in a Python host; fmi2FreeInstance without
# fmpy's dlclose, as the master does, so the library is still loaded at exit
HOST = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="i")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
fmu.doStep(0.0, 0.1)
fmu.terminate()
fmu.fmi2FreeInstance(fmu.component)
"""


def test_patch_changes_one_instruction_and_the_fmus_ship_it(fmu_paths):
    original = RUNTIME.read_bytes()
    patched = patch_exit_use_after_free(original)
    changed = [i for i, (a, b) in enumerate(zip(original, patched, strict=True)) if a != b]
    assert len(changed) == 1
    assert (original[changed[0]], patched[changed[0]]) == (0x55, 0xC3)  # push %rbp -> ret
    with zipfile.ZipFile(fmu_paths["Reference"]) as z:
        assert z.read("binaries/linux64/Reference_pythonfmu.so") == patched


def test_patch_refuses_a_runtime_it_does_not_know():
    with pytest.raises(BuildError, match="finalizePythonInterpreter not found"):
        patch_exit_use_after_free(b"\x7fELF" + bytes(200))


@pytest.mark.slow
@pytest.mark.parametrize("patched", [False, True], ids=["unpatched", "patched"])
def test_exit_use_after_free_under_valgrind(tmp_path, patched):
    fmu = build_fmu("Reference", tmp_path / "fmu", patch_runtime=patched)
    log = tmp_path / "valgrind.log"
    proc = subprocess.run(
        ["valgrind", f"--log-file={log}", sys.executable, "-c", HOST, str(fmu)],
        capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = log.read_text()
    assert "ERROR SUMMARY" in text  # valgrind ran the host to its end
    # the unpatched runtime shows the invalid access at every exit, the patched one never
    uaf = [b for b in text.split("\n==") if "finalizePythonInterpreter" in b]
    assert len(uaf) == (0 if patched else 1), text[-3000:]
