"""Vessel configuration (issue #10 item 9): unknown keys rejected with a suggestion, every
key documented, JSON Schemas of vessel.toml and the sidecar that agree with the loader.

jsonschema is not installed in .venv, so the agreement is checked two ways: the committed
schemas equal the ones generated from the loader's key tables, and a small validator of
the JSON Schema keywords the schemas use (type, enum, minimum, maximum, pattern,
minLength, required, additionalProperties, dependentRequired; JSON Schema 2020-12
validation §6) accepts and rejects the same documents as the loader: every file of
sample_trials/ and a set of broken variants of them.
"""

from __future__ import annotations

import copy
import datetime as dt
import json
import math
import re
import tomllib
from pathlib import Path

import pytest

from seatrial import criterion
from seatrial import vessel as V
from seatrial.common.errors import VesselConfigError
from seatrial.common.resources import SCHEMAS_DIR
from seatrial.run.jobs import RunOptions
from seatrial.sim.rawwriters import write_vessel_toml

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_trials"
DOC = ROOT / "docs" / "configuration.md"
VESSEL_TOMLS = sorted(SAMPLE.glob("*/vessel.toml"))
SIDECARS = sorted(p for p in SAMPLE.glob("*/*.toml") if p.name != "vessel.toml")
CARGO_A = tomllib.loads((SAMPLE / "cargo-a" / "vessel.toml").read_text())


# --------------------------------------------------------------------------- unknown keys
def test_top_level_typo_rejected_with_suggestion(tmp_path):
    """Before: `wake_fracton` was kept in Vessel.extra and wake_fraction estimated."""
    p = tmp_path / "cargo-a" / "vessel.toml"
    data = dict(CARGO_A)
    data["wake_fracton"] = data.pop("wake_fraction")
    write_vessel_toml(p, data)
    with pytest.raises(VesselConfigError) as err:
        V.load_vessel(p)
    assert str(err.value) == f"{p}: unknown key 'wake_fracton' (did you mean 'wake_fraction'?)"
    assert err.value.key == "wake_fracton" and err.value.path == str(p)


def test_typo_rejects_the_vessels_trials_in_the_ledger(tmp_path):
    """Through the driver: the trial of a vessel whose vessel.toml has a typo is rejected with
    the documented reason, not analysed with an estimated wake fraction."""
    import duckdb

    from seatrial.run import driver

    folder = tmp_path / "archive" / "cargo-a"
    data = dict(CARGO_A)
    data["wake_fracton"] = data.pop("wake_fraction")
    write_vessel_toml(folder / "vessel.toml", data)
    (folder / "zz.csv").write_text("timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn\n")
    out = tmp_path / "out"
    driver.run(RunOptions(archive=tmp_path / "archive", out=out, executor="serial", traces="none",
                                 gaps=False))
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        status, reason = con.execute("SELECT status, reason FROM files WHERE path = 'cargo-a/zz.csv'").fetchone()
    finally:
        con.close()
    assert status == "rejected"
    assert reason == (f"invalid_vessel_toml: {folder / 'vessel.toml'}: unknown key 'wake_fracton' "
                      f"(did you mean 'wake_fraction'?)")


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d["resistance"].update(model_ruu=d["resistance"].pop("model_r_uu")),
     "unknown key 'resistance.model_ruu' (did you mean 'resistance.model_r_uu'?)"),
    (lambda d: d["autopilot"].update(kP=d["autopilot"].pop("kp")),
     "unknown key 'autopilot.kP' (did you mean 'autopilot.kp'?)"),
    (lambda d: d.update(kd=3.0), "unknown key 'kd' (it belongs in the [autopilot] table)"),
    (lambda d: d.update(rudder_kapa=0.7, colour="red"),
     "unknown keys 'colour', 'rudder_kapa' (did you mean 'rudder_kappa'?)"),
    (lambda d: d.update(scale_ratio=0.5), "key 'scale_ratio'"),
])
def test_sub_table_and_misplaced_keys(mutate, message):
    data = copy.deepcopy(CARGO_A)
    mutate(data)
    with pytest.raises(VesselConfigError, match=re.escape(message)):
        V.parse_vessel(data, "x/vessel.toml")


def test_sidecar_typo_rejected_with_suggestion(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text('kind = "zigzag"\ntriger_deg = 10.0\n')
    with pytest.raises(VesselConfigError) as err:
        V.load_sidecar(p)
    assert str(err.value) == f"{p}: unknown key 'triger_deg' (did you mean 'trigger_deg'?)"


# --------------------------------------------------------------------------- former extras
def test_hasegawa_keys_are_real_keys():
    """rudder_epsilon, rudder_kappa, propeller_kt_over_j2 were read from Vessel.extra by the
    criterion stage only; now parsed, range-checked at load and used (not estimated)."""
    v = V.parse_vessel(dict(CARGO_A, rudder_epsilon=0.868, rudder_kappa=0.675, propeller_kt_over_j2=0.38))
    assert (v.rudder_epsilon, v.rudder_kappa, v.propeller_kt_over_j2) == (0.868, 0.675, 0.38)
    row = criterion.weighting_factors(v)[0]
    assert (row["epsilon"], row["kappa"], row["kt_over_j2"]) == (0.868, 0.675, 0.38)
    assert not {"rudder_epsilon", "rudder_kappa", "propeller_kt_over_j2"} & set(row["estimated_inputs"].split(","))
    with pytest.raises(VesselConfigError, match="rudder_kappa.*outside the plausible range 0..2"):
        V.parse_vessel(dict(CARGO_A, rudder_kappa=5.0), "x/vessel.toml")
    assert not hasattr(v, "extra")


# --------------------------------------------------------------------------- schemas and docs are current
@pytest.mark.parametrize("name", sorted(V.SCHEMA_FILES))
def test_committed_schema_is_the_generated_one(name):
    """The schema is generated from the loader's key table (one source); regenerate with
    `python -m seatrial.vessel schemas`."""
    assert (SCHEMAS_DIR / name).read_text(encoding="utf-8") == V.schema_text(name)


def test_docs_tables_are_the_generated_ones():
    text = DOC.read_text(encoding="utf-8")
    a, b = text.index(V.DOC_BEGIN) + len(V.DOC_BEGIN), text.index(V.DOC_END)
    assert text[a:b] == "\n" + V.configuration_tables_markdown()


def test_every_key_a_stage_reads_is_documented():
    """Every key of the tables appears in docs/configuration.md with its unit and range."""
    text = DOC.read_text(encoding="utf-8")
    keys = [("", k) for k in V.VESSEL_KEYS + V.SIDECAR_KEYS]
    keys += [(f"{t}.", k) for t, ks in V.VESSEL_TABLES.items() for k in ks]
    for prefix, k in keys:
        line = next((ln for ln in text.splitlines() if ln.startswith(f"| `{prefix}{k.name}` |")), None)
        assert line, k.name
        assert k.stage and k.stage in line and k.doc in line
        if k.range:
            assert f"{k.range[0]:g} .. {k.range[1]:g}" in line


# --------------------------------------------------------------------------- a small JSON Schema validator
_TYPES = {"string": str, "object": dict}


def _is_type(value, t) -> bool:
    if t == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if t == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, _TYPES[t])


def schema_errors(value, schema, where="") -> list[str]:
    """Violations of ``schema`` (the keywords the seatrial schemas use; 2020-12 semantics)."""
    errs = []
    types = schema.get("type")
    if types is not None:
        types = [types] if isinstance(types, str) else types
        if not any(_is_type(value, t) for t in types):
            return [f"{where}: type {type(value).__name__} not in {types}"]
    if "enum" in schema and not any(value == e and type(value) is type(e) for e in schema["enum"]):
        errs.append(f"{where}: {value!r} not in enum")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if "minimum" in schema and not value >= schema["minimum"]:
            errs.append(f"{where}: below minimum")
        if "maximum" in schema and not value <= schema["maximum"]:
            errs.append(f"{where}: above maximum")
        if not math.isfinite(value):
            errs.append(f"{where}: not a JSON number")
    if isinstance(value, str):
        if len(value) < schema.get("minLength", 0):
            errs.append(f"{where}: shorter than minLength")
        if "pattern" in schema and not re.search(schema["pattern"], value):
            errs.append(f"{where}: does not match {schema['pattern']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for k in schema.get("required", []):
            if k not in value:
                errs.append(f"{where}.{k}: required")
        for k, deps in schema.get("dependentRequired", {}).items():
            if k in value:
                errs += [f"{where}.{d}: required with {k}" for d in deps if d not in value]
        for k, v in value.items():
            if k in props:
                errs += schema_errors(v, props[k], f"{where}.{k}")
            elif schema.get("additionalProperties") is False:
                errs.append(f"{where}.{k}: additional property")
    return errs


def _json(data):
    """A parsed TOML document as JSON data (TOML dates become ISO strings)."""
    return json.loads(json.dumps(data, default=lambda o: o.isoformat() if isinstance(o, (dt.date, dt.time)) else o))


def _schema(name):
    return json.loads((SCHEMAS_DIR / name).read_text(encoding="utf-8"))


def _loader_accepts(kind, data) -> bool:
    try:
        V.parse_vessel(data) if kind == "vessel" else V.parse_sidecar(data)
    except VesselConfigError:
        return False
    return True


@pytest.mark.parametrize("path", VESSEL_TOMLS + SIDECARS, ids=lambda p: str(p.relative_to(SAMPLE)))
def test_every_sample_file_validates(path):
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    kind = "vessel" if path.name == "vessel.toml" else "sidecar"
    assert schema_errors(_json(data), _schema(f"{kind}.schema.json")) == []
    assert _loader_accepts(kind, data)


def test_validator_is_not_vacuous():
    s = _schema("vessel.schema.json")
    assert schema_errors({}, s) and schema_errors(dict(_json(CARGO_A), lpp_m="150"), s)


SIDECAR_OK = {"kind": "zigzag", "rudder_deg": 10.0, "trigger_deg": 10.0, "first_side": "port",
              "date": "2026-03-02", "notes": "", "loading": "full", "format": "bridgelog_eu"}
VESSEL_MUTATIONS = {
    "typo": lambda d: d.update(wake_fracton=0.3),
    "string_number": lambda d: d.update(lpp_m="150"),
    "bool_number": lambda d: d.update(beam_m=True),
    "too_long": lambda d: d.update(lpp_m=501.0),
    "at_max": lambda d: d.update(lpp_m=500),
    "negative_wake": lambda d: d.update(wake_fraction=-0.1),
    "hull_form": lambda d: d.update(hull_form="yacht"),
    "sign": lambda d: d.update(rudder_sign="Port"),
    "missing_name": lambda d: d.pop("name"),
    "empty_name": lambda d: d.update(name=""),
    "table_typo": lambda d: d["derivatives"].update(m_yy=0.01),
    "table_not_table": lambda d: d.update(autopilot=1.5),
    "model_r_uu_alone": lambda d: d["resistance"].pop("model_lpp_m"),
    "kd_range": lambda d: d["autopilot"].update(kd=-1.0),
    "epsilon_ok": lambda d: d.update(rudder_epsilon=1.0),
    "epsilon_range": lambda d: d.update(rudder_epsilon=0.1),
}
SIDECAR_MUTATIONS = {
    "rudder_0": {"rudder_deg": 0}, "rudder_1000": {"rudder_deg": 1000}, "trigger_neg": {"trigger_deg": -5},
    "rudder_int": {"rudder_deg": 20}, "kind": {"kind": "turning_circle"}, "format_path": {"format": "../../x"},
    "format_ext": {"format": "x.toml"}, "side_alias": {"first_side": "stbd"}, "side_int": {"first_side": -1},
    "side_bad": {"first_side": "left"}, "date_bad": {"date": "02.03.2026"}, "date_time": {"date": "2026-03-02T10:00Z"},
    "notes_number": {"notes": 5}, "typo": {"kinds": "zigzag"}, "date_empty": {"date": ""},
}


@pytest.mark.parametrize("name", sorted(VESSEL_MUTATIONS))
def test_schema_and_loader_agree_on_vessel_variants(name):
    data = copy.deepcopy(CARGO_A)
    VESSEL_MUTATIONS[name](data)
    errs = schema_errors(_json(data), _schema("vessel.schema.json"))
    assert _loader_accepts("vessel", data) == (errs == []), errs


@pytest.mark.parametrize("name", sorted(SIDECAR_MUTATIONS))
def test_schema_and_loader_agree_on_sidecar_variants(name):
    data = dict(SIDECAR_OK, **SIDECAR_MUTATIONS[name])
    errs = schema_errors(_json(data), _schema("sidecar.schema.json"))
    assert _loader_accepts("sidecar", data) == (errs == []), errs


def test_schema_properties_are_the_loader_keys():
    """Names, types and ranges of the committed schema equal the key tables."""
    vs, ss = _schema("vessel.schema.json"), _schema("sidecar.schema.json")
    for schema, keys in ((vs, V.VESSEL_KEYS), (ss, V.SIDECAR_KEYS)):
        props = {k: p for k, p in schema["properties"].items() if k not in V.VESSEL_TABLES}
        assert list(props) == [k.name for k in keys]
        for k in keys:
            p = props[k.name]
            assert k.type in ([p["type"]] if isinstance(p["type"], str) else p["type"])
            assert (p.get("minimum"), p.get("maximum")) == (k.range or (None, None))
    for t, keys in V.VESSEL_TABLES.items():
        assert list(vs["properties"][t]["properties"]) == [k.name for k in keys]
    assert vs["required"] == [k.name for k in V.VESSEL_KEYS if k.required]


def test_sample_trials_still_load_and_run_unchanged():
    """The stricter loader accepts the committed archive as it is (no file there needed a change)."""
    for p in VESSEL_TOMLS:
        V.load_vessel(p)
    for p in SIDECARS:
        V.load_sidecar(p)
    assert len(VESSEL_TOMLS) == 4 and len(SIDECARS) >= 16


def test_scale_ratio_gives_the_full_scale_l_over_v():
    """A 7 m model of a 320 m tanker at 1.18 m/s (issue #12): the IMO limits must use the
    full-scale L/V = model L/V * sqrt(lambda) (Froude scaling), about 40 s, not the model's 5.9 s."""
    data = copy.deepcopy(CARGO_A)
    data.update(lpp_m=7.0, speed_kn=1.18 / 0.514444, scale_ratio=320.0 / 7.0)
    v = V.parse_vessel(data, "x/vessel.toml")
    model_lv = 7.0 / 1.18
    assert v.l_over_v_s == pytest.approx(model_lv * (320.0 / 7.0) ** 0.5, rel=1e-4)
    assert v.l_over_v_s == pytest.approx(40.1, abs=0.1)
    from seatrial.physics.imo import overshoot_limits
    first, second = overshoot_limits(v.l_over_v_s, 10.0, 10.0)[:2]
    assert (first, second) == (20.0, 40.0)   # MSC.137(76) 5.3.3: the L/V >= 30 s band


def test_a_vessel_row_gives_the_vessel_back_with_its_windage():
    """Vessel.to_row / Vessel.from_row are inverses (the vessels table, schema 9): a vessel
    rebuilt from its row (`seatrial gaps`, `seatrial trace`) keeps vessel.toml's windage
    (issue #22), and a vessel without it keeps the estimate (None)."""
    import dataclasses

    from helpers import cargo_vessel

    v = dataclasses.replace(cargo_vessel(), windage_lateral_m2=2150.0, windage_frontal_m2=480.0,
                            windage_centroid_m=-12.5)
    assert V.Vessel.from_row(v.to_row()) == v
    plain = cargo_vessel()
    assert V.Vessel.from_row(plain.to_row()) == plain and plain.windage_lateral_m2 is None
