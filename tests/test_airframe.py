"""Airframe files: presets, generic parameter access, and one distinct error per kind of bad file."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from helirobust.errors import AirframeError, UnsupportedError
from helirobust.heli.airframe import (
    PRESET_DIR,
    VECTOR_FIELDS,
    VECTOR_INDEX,
    Airframe,
    list_presets,
    load_airframe,
)
from helirobust.heli.signals import INPUTS

XCELL = PRESET_DIR / "xcell60.toml"


def _xcell_doc() -> dict:
    return tomllib.loads(XCELL.read_text())


def _write(tmp_path: Path, doc: dict, name: str = "user.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(doc))
    return path


def _error(tmp_path: Path, doc: dict) -> AirframeError:
    with pytest.raises(AirframeError) as info:
        load_airframe(_write(tmp_path, doc))
    return info.value


# ---------------------------------------------------------------------------------------------------------
# presets
# ---------------------------------------------------------------------------------------------------------


def test_presets_are_listed_with_kind_and_source():
    presets = {p.name: p for p in list_presets()}
    assert set(presets) == {"xcell60", "r50"}
    assert presets["xcell60"].kind == "nonlinear"
    assert presets["r50"].kind == "linear"
    assert "Gavrilets" in presets["xcell60"].source
    assert "Mettler" in presets["r50"].source
    assert all(Path(p.path).is_file() for p in presets.values())


def test_xcell60_values_are_table_15_1():
    a = load_airframe("xcell60")
    # Expected values: Gavrilets 2015, Table 15.1 (airframes.md section 1).
    assert a.kind == "nonlinear" and a.name == "xcell60"
    assert a.parameter("mass.m") == 8.2
    assert (a.inertia.I_xx, a.inertia.I_yy, a.inertia.I_zz, a.inertia.I_xz) == (0.18, 0.34, 0.28, 0.0)
    assert a.parameter("main_rotor.K_beta") == 54.0
    assert a.parameter("main_rotor.Omega") == 167.0
    assert a.parameter("main_rotor.R") == 0.775
    assert a.parameter("flapping.gamma_fb") == 0.8
    assert a.parameter("flapping.A_lon") == a.parameter("flapping.B_lat") == 4.2
    assert a.parameter("tail_rotor.gear_ratio") == 4.66
    assert a.parameter("fuselage.S_y") == 0.22
    assert a.parameter("horizontal_stabilizer.l") == 0.71
    # Actuator limits from [G15]'s actuator section: cyclic +-0.096, collective +-0.183, tail +-0.38 rad.
    assert a.input_limits() == {"delta_e": (-0.183, 0.183), "delta_c": (-0.096, 0.096),
                                "delta_a": (-0.096, 0.096), "delta_p": (-0.38, 0.38)}
    assert (a.actuators.servo_wn, a.actuators.servo_zeta) == (36.0, 0.5)
    assert dict(a.block_sources)["mass"].startswith("[G15]")


def test_r50_is_linear_with_the_published_parameters():
    b = load_airframe("r50")
    assert b.kind == "linear"
    # Expected: the 40 published values of airframes.md section 2 (plus g = 32.2 ft/s^2).
    assert len(b.parameter_names()) == 41
    assert b.parameter("identified.Lb") == 166.1
    assert b.parameter("identified.tau_s") == 0.3415
    assert b.parameter("identified.Zcol") == -45.84
    assert b.parameter("identified.g") == 32.2
    assert b.mass is None and b.main_rotor is None
    assert b.input_limits() == {n: (-math.inf, math.inf) for n in INPUTS}
    with pytest.raises(UnsupportedError, match="no mass"):
        b.with_mass(60.0)
    with pytest.raises(UnsupportedError, match="hover-only"):
        b.to_vector()
    with pytest.raises(AirframeError, match="unknown parameter"):
        b.parameter("mass.m")


def test_unknown_preset_or_missing_file_names_the_presets():
    with pytest.raises(AirframeError, match="no preset named 'xcell61'.*r50, xcell60"):
        load_airframe("xcell61")


def test_user_file_by_path(tmp_path):
    doc = _xcell_doc()
    doc["name"] = "heavy-xcell"
    doc["mass"]["m"] = 9.5
    a = load_airframe(_write(tmp_path, doc))
    assert a.name == "heavy-xcell" and a.mass.m == 9.5
    assert a.path.endswith("user.toml")
    # A file without a name takes its stem.
    del doc["name"]
    assert load_airframe(_write(tmp_path, doc, "my_heli.toml")).name == "my_heli"


def test_a_file_read_again_is_the_same_airframe_until_it_changes(tmp_path):
    """Files read before are kept (frozen airframes), keyed by their text: a rewritten file is read again, however
    soon after (the same size and modification time would not tell it)."""
    doc = _xcell_doc()
    path = _write(tmp_path, doc)
    first = load_airframe(path)
    assert load_airframe(path) is first
    doc["mass"]["m"] = 9.5
    _write(tmp_path, doc)
    again = load_airframe(path)
    assert again is not first and again.mass.m == 9.5 and first.mass.m != 9.5


def test_to_dict_round_trips_through_toml(tmp_path):
    a = load_airframe("xcell60")
    path = tmp_path / "copy.toml"
    path.write_text(tomli_w.dumps(a.to_dict()))
    b = load_airframe(path)
    assert b.parameter_names() == a.parameter_names()
    assert all(b.parameter(n) == a.parameter(n) for n in a.parameter_names())


# ---------------------------------------------------------------------------------------------------------
# generic parameter access
# ---------------------------------------------------------------------------------------------------------


def test_parameter_names_and_vector_layout():
    a = load_airframe("xcell60")
    names = a.parameter_names()
    assert names[0] == "mass.m" and "inertia.I_xz" in names and "actuators.servo_wn" in names
    assert len(set(names)) == len(names)
    v = a.to_vector()
    assert v.shape == (len(VECTOR_FIELDS),) and v.dtype == np.float64
    for n in VECTOR_FIELDS:
        assert v[VECTOR_INDEX[n]] == a.parameter(n)
    v[0] = -1.0  # a copy: the airframe is untouched
    assert a.to_vector()[0] == 8.2


def test_with_parameter_returns_a_validated_copy():
    a = load_airframe("xcell60")
    b = a.with_parameter("inertia.I_xx", 0.2)
    assert b.inertia.I_xx == 0.2 and a.inertia.I_xx == 0.18
    assert b.to_vector()[VECTOR_INDEX["inertia.I_xx"]] == 0.2
    assert a.with_mass(9.0).parameter("mass.m") == 9.0
    c = a.with_parameters({"inertia.I_xz": 0.01, "main_rotor.K_beta": 60.0})
    assert (c.inertia.I_xz, c.main_rotor.K_beta) == (0.01, 60.0)
    with pytest.raises(AirframeError) as info:
        a.with_parameter("inertia.I_yy", 0.0)
    assert info.value.field == "inertia.I_yy" and "positive" in info.value.reason
    with pytest.raises(AirframeError, match="mass.m: must be positive"):
        a.with_mass(-1.0)
    with pytest.raises(AirframeError, match="finite"):
        a.with_parameter("main_rotor.h", float("nan"))
    with pytest.raises(AirframeError, match="expected a number"):
        a.with_parameter("main_rotor.h", "high")
    with pytest.raises(AirframeError, match="unknown parameter; block 'mass' has m"):
        a.with_parameter("mass.M", 1.0)
    with pytest.raises(AirframeError, match="block.field"):
        a.parameter("mass")
    with pytest.raises(AirframeError, match="positive definite"):
        a.with_parameter("inertia.I_xz", 0.3)  # 0.09 > I_xx I_zz = 0.0504
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.mass.m = 3.0  # type: ignore[misc]


# ---------------------------------------------------------------------------------------------------------
# every kind of bad file gives its own error, naming the field
# ---------------------------------------------------------------------------------------------------------


def test_unknown_key_in_a_block(tmp_path):
    doc = _xcell_doc()
    doc["main_rotor"]["radius"] = 0.8
    err = _error(tmp_path, doc)
    assert err.field == "main_rotor.radius" and err.reason.startswith("unknown key")
    assert err.source.endswith("user.toml")


def test_unknown_top_level_block(tmp_path):
    doc = _xcell_doc()
    doc["engine"] = {"P_max": 2000.0}
    err = _error(tmp_path, doc)
    assert err.field == "engine" and "unknown key" in err.reason


def test_missing_field(tmp_path):
    doc = _xcell_doc()
    del doc["inertia"]["I_zz"]
    err = _error(tmp_path, doc)
    assert err.field == "inertia.I_zz" and err.reason.startswith("missing required field")


def test_missing_block(tmp_path):
    doc = _xcell_doc()
    del doc["fuselage"]
    err = _error(tmp_path, doc)
    assert err.field == "fuselage" and "missing required block" in err.reason


def test_missing_kind(tmp_path):
    doc = _xcell_doc()
    del doc["kind"]
    err = _error(tmp_path, doc)
    assert err.field == "kind" and "missing" in err.reason


def test_bad_kind(tmp_path):
    doc = _xcell_doc()
    doc["kind"] = "quadrotor"
    err = _error(tmp_path, doc)
    assert err.field == "kind" and "must be one of" in err.reason


@pytest.mark.parametrize("field, value", [("mass.m", 0.0), ("mass.m", -8.2), ("inertia.I_xx", 0.0),
                                          ("inertia.I_zz", -0.28)])
def test_nonpositive_mass_or_inertia(tmp_path, field, value):
    doc = _xcell_doc()
    block, name = field.split(".")
    doc[block][name] = value
    err = _error(tmp_path, doc)
    assert err.field == field and err.reason.startswith("must be positive")


def test_inertia_not_positive_definite(tmp_path):
    doc = _xcell_doc()
    doc["inertia"]["I_xz"] = -0.25  # I_xz^2 = 0.0625 > I_xx I_zz = 0.0504
    err = _error(tmp_path, doc)
    assert err.field == "inertia.I_xz" and "positive definite" in err.reason


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_number(tmp_path, value):
    doc = _xcell_doc()
    doc["main_rotor"]["h"] = value
    err = _error(tmp_path, doc)
    assert err.field == "main_rotor.h" and err.reason.startswith("must be a finite number")


@pytest.mark.parametrize("value", ["0.775", True, [0.775], {"v": 1.0}])
def test_wrong_type(tmp_path, value):
    doc = _xcell_doc()
    doc["main_rotor"]["R"] = value
    err = _error(tmp_path, doc)
    assert err.field == "main_rotor.R" and err.reason.startswith("expected a number")


def test_block_that_is_not_a_table(tmp_path):
    doc = _xcell_doc()
    doc["mass"] = 8.2
    err = _error(tmp_path, doc)
    assert err.field == "mass" and "expected a table" in err.reason


def test_negative_area_and_fraction_out_of_range(tmp_path):
    doc = _xcell_doc()
    doc["fuselage"]["S_x"] = -0.1
    err = _error(tmp_path, doc)
    assert err.field == "fuselage.S_x" and "nonnegative" in err.reason
    doc = _xcell_doc()
    doc["vertical_fin"]["eps_tr"] = 1.5
    err = _error(tmp_path, doc)
    assert err.field == "vertical_fin.eps_tr" and "[0, 1]" in err.reason


def test_actuator_limits_out_of_order(tmp_path):
    doc = _xcell_doc()
    doc["actuators"]["delta_c_min"] = 0.1
    err = _error(tmp_path, doc)
    assert err.field == "actuators.delta_c_min" and "below the upper limit" in err.reason


def test_not_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[mass\nm = 8.2\n")
    with pytest.raises(AirframeError) as info:
        load_airframe(path)
    assert info.value.field == "<file>" and "not valid TOML" in info.value.reason


def test_linear_file_rejects_nonlinear_blocks(tmp_path):
    doc = tomllib.loads((PRESET_DIR / "r50.toml").read_text())
    doc["mass"] = {"m": 60.0}
    err = _error(tmp_path, doc)
    assert err.field == "mass" and "unknown key for a linear airframe" in err.reason


def test_airframe_is_hashable_and_comparable():
    a, b = load_airframe("xcell60"), load_airframe("xcell60")
    assert a == b and hash(a) == hash(b)
    assert a != a.with_mass(9.0)
    assert isinstance(a, Airframe)
