"""Parameter sets: shipped files load; bad files and overrides fail naming the key."""

import math
from pathlib import Path

import pytest

from remus_cosim.plant.params import (
    COEFFICIENTS,
    DATA_DIR,
    ParameterError,
    RemusParams,
    available_sets,
    load_parameter_set,
)

DISPUTED = {"K_pdot", "K_pabsp", "Y_vabsv", "M_qabsq", "N_rabsr"}


def test_shipped_sets_load_and_differ_only_in_the_five_disputed():
    assert {"prestero2001", "prestero2001_printed"} <= set(available_sets())
    sym = load_parameter_set()
    printed = load_parameter_set("prestero2001_printed")
    assert sym.name == "prestero2001" and printed.name == "prestero2001_printed"
    differ = {k for k in COEFFICIENTS if getattr(sym, k) != getattr(printed, k)}
    assert differ == DISPUTED
    assert sym.Y_vabsv == sym.Z_wabsw and sym.M_qabsq == sym.N_rabsr
    assert printed.Y_vabsv == -1310.0 and printed.M_qabsq == -188.0


def test_every_entry_has_unit_and_source():
    p = load_parameter_set()
    assert set(p.units) == set(COEFFICIENTS) == set(p.sources)
    assert all(p.sources[k].strip() for k in COEFFICIENTS)
    assert p.units["m"] == "kg" and p.units["fin_limit"] == "rad"


def test_key_figures():
    p = load_parameter_set()
    assert p.X_prop_nominal == 3.86 and p.rpm_nominal == 1500.0
    assert math.isclose(math.degrees(p.fin_limit), 13.6, abs_tol=0.01)
    assert p.B > p.W  # Prestero's vehicle is buoyant
    assert math.isclose(p.m * p.g, p.W, rel_tol=1e-3)


def test_by_path_equals_by_name():
    assert load_parameter_set(DATA_DIR / "prestero2001.toml") == load_parameter_set("prestero2001")


def _write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (DATA_DIR / "prestero2001.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def _replace_line(tmp_path: Path, prefix: str, new: str) -> Path:
    lines = (DATA_DIR / "prestero2001.toml").read_text().splitlines()
    hits = [i for i, ln in enumerate(lines) if ln.startswith(prefix)]
    assert len(hits) == 1
    lines[hits[0]] = new
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines))
    return path


def _load_error(path: Path) -> str:
    with pytest.raises(ParameterError) as info:
        load_parameter_set(path)
    return str(info.value)


def test_unknown_key(tmp_path):
    extra = 'X_uu = { value = 1.0, unit = "kg/m", source = "x" }'
    path = _write_variant(tmp_path, "[damping]\n", f"[damping]\n{extra}\n")
    msg = _load_error(path)
    assert "bad.toml" in msg and "[damping] X_uu: unknown coefficient" in msg


def test_missing_key(tmp_path):
    text = (DATA_DIR / "prestero2001.toml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("N_ur ")]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines))
    assert "N_ur: missing" in _load_error(path)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite(tmp_path, value):
    path = _write_variant(tmp_path, "X_uabsu = { value = -1.62,", f"X_uabsu = {{ value = {value},")
    assert "X_uabsu: value must be finite" in _load_error(path)


@pytest.mark.parametrize(("key", "old"), [
    ("m", "m   = { value = 30.48,"),
    ("B", "B   = { value = 306.0,"),
    ("I_yy", "I_yy = { value = 3.45,"),
    ("W", "W   = { value = 299.0,"),
])
@pytest.mark.parametrize("bad", ["0.0", "-1.0"])
def test_impossible_values(tmp_path, key, old, bad):
    new = old.split("value = ")[0] + f"value = {bad},"
    path = _write_variant(tmp_path, old, new)
    assert f"{key}: must be > 0" in _load_error(path)


def test_negative_time_constant(tmp_path):
    path = _write_variant(tmp_path, "fin_time_constant  = { value = 0.1,",
                          "fin_time_constant  = { value = -0.1,")
    assert "fin_time_constant: must be >= 0" in _load_error(path)


def test_value_not_a_number_and_missing_source(tmp_path):
    path = _replace_line(tmp_path, "M_uw ", 'M_uw = { value = "24", unit = "kg" }')
    msg = _load_error(path)
    assert "[lift_and_cross_terms] M_uw: missing source" in msg
    assert "M_uw: value must be a number" in msg


def test_bare_number_entry(tmp_path):
    path = _replace_line(tmp_path, "x_fin ", "x_fin = -0.638")
    assert "[fins] x_fin: must be an inline table" in _load_error(path)


def test_duplicate_key(tmp_path):
    extra = 'N_ur = { value = -2.0, unit = "kg m/rad", source = "x" }'
    path = _write_variant(tmp_path, "[fins]\n", f"[fins]\n{extra}\n")
    assert "[fins] N_ur: given twice" in _load_error(path)


def test_unknown_set_and_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="unknown parameter set 'nope'.*prestero2001"):
        load_parameter_set("nope")
    with pytest.raises(ParameterError, match="not found"):
        load_parameter_set(tmp_path / "absent.toml")


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[rigid_body\nm = 1")
    assert "broken.toml: not valid TOML" in _load_error(path)


def test_replace_validates_and_keeps_frozen():
    p = load_parameter_set()
    q = p.replace(B=p.W, fin_time_constant=0.0)
    assert q.B == p.W and q.fin_time_constant == 0.0 and p.B == 306.0
    with pytest.raises(ParameterError, match="I_xx: must be > 0"):
        p.replace(I_xx=0.0)
    with pytest.raises(ParameterError, match="Z_wdot: value must be finite"):
        p.replace(Z_wdot=float("nan"))
    with pytest.raises(ParameterError, match="unknown coefficient.*Zz"):
        p.replace(Zz=1.0)
    with pytest.raises(ParameterError, match="m.*must be a number"):
        p.replace(m="heavy")
    with pytest.raises(AttributeError):
        p.m = 1.0  # frozen
    assert isinstance(q, RemusParams)
