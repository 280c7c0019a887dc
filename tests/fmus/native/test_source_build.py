"""A tool builds a native FMU's binary from its sources/ alone, and gets the same numbers.

fmpy 0.3.32's source-code FMU build (``fmpy.build.build_platform_binary``: cmake and the
system's C compiler over the modelDescription's SourceFiles) is what a tool on a platform we
do not ship would run. Here: the linux64 binary is deleted, rebuilt from sources/ by fmpy,
and the rebuilt FMU runs a closed loop with the shipped FMUs bit for bit like the original.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from remus_cosim.fmus.native.build import build_native_fmu, native_models
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    for m in native_models():
        build_native_fmu(m, out)
    return out


def _rebuilt(fmu: Path, work: Path) -> Path:
    from fmpy.build import build_platform_binary

    unzipped = work / fmu.stem
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    build_dir = work / f"{fmu.stem}_build"
    build_dir.mkdir()
    build_platform_binary(unzipped, build_dir=build_dir)
    binary = unzipped / "binaries" / "x86_64-linux" / f"{fmu.stem}.so"
    if not binary.exists():  # fmpy installs into the FMI 2.0 folder for 2.0 FMUs
        binary = unzipped / "binaries" / "linux64" / f"{fmu.stem}.so"
    assert binary.exists(), sorted(p.relative_to(unzipped) for p in unzipped.rglob("*"))
    out = work / "fmus" / fmu.name
    out.parent.mkdir(exist_ok=True)
    with zipfile.ZipFile(out, "w") as z:
        for p in sorted(unzipped.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(unzipped).as_posix())
    return out


def _run(path: Path, fmu_dir: Path):
    sc = load_scenario(path, overrides=["simulation.stop=20"], fmu_dir=fmu_dir)
    master, f = master_for(sc)
    try:
        return master.run(catch_signals=False)
    finally:
        f.close()


def test_a_binary_rebuilt_from_the_sources_by_fmpy_gives_the_same_numbers(native_dir, tmp_path):
    if shutil.which("cmake") is None or shutil.which("cc") is None:
        pytest.skip("fmpy's source build needs cmake and a C compiler (apt-get install cmake gcc)")
    shipped = {m: native_dir / f"{m}.fmu" for m in ("RemusPlant", "RbfSmcController",
                                                    "Reference")}
    rebuilt = {m: _rebuilt(p, tmp_path) for m, p in shipped.items()}
    scenario = SHIPPED_DIR / "remus6dof_depth_heading.toml"
    a = _run(scenario, native_dir)
    b = _run(scenario, next(iter(rebuilt.values())).parent)
    assert a.status == b.status == "completed" and a.n_rows == b.n_rows > 1000
    np.testing.assert_array_equal(b.values, a.values)
