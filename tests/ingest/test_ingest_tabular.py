"""Canonical CSV, the bridgelog_eu format file, and a logger added by one TOML file."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import EPOCH_2026, bridgelog_eu, canonical_csv, cargo_vessel, zigzag

from seatrial.common.columns import validate_frame
from seatrial.common.errors import TrialDataError
from seatrial.common.resources import FORMATS_DIR
from seatrial.ingest import ingest_file
from seatrial.ingest.formats import load_format
from seatrial.physics.units import KNOT
from seatrial.vessel import TrialMeta


@pytest.fixture(scope="module")
def trial():
    return zigzag(duration_s=200.0, psi0=350.0, seed=1)


def _check(res, tr):
    f = res.frame
    assert validate_frame(f) == []
    np.testing.assert_allclose(f["t"], tr.t, atol=1e-6)
    np.testing.assert_allclose(np.mod(f["heading_deg"], 360.0), tr.heading, atol=1e-9)
    assert f["heading_deg"].max() > 360.0  # unwrapped through 0/360
    np.testing.assert_allclose(f["rudder_deg"], tr.rudder, atol=1e-12)
    np.testing.assert_allclose(f["yaw_rate_deg_s"], tr.rot / 60.0, rtol=1e-12)
    np.testing.assert_allclose(f["speed_mps"], tr.sog_kn * KNOT, rtol=1e-12)


def test_canonical_csv_iso(tmp_path, trial):
    p = tmp_path / "a.csv"
    p.write_text(canonical_csv(trial))
    res = ingest_file(p, cargo_vessel(), TrialMeta())
    assert res.source_format == "canonical_csv" and res.lines_total == trial.t.size
    assert res.frame["timestamp"].iloc[0].timestamp() == pytest.approx(EPOCH_2026)
    _check(res, trial)


def test_canonical_csv_seconds_and_yaw_rate(tmp_path, trial):
    text = canonical_csv(trial, seconds=True).splitlines()
    rows = ["t_s,heading_deg,rudder_deg,yaw_rate_deg_s,sog_kn"]
    for ln in text[1:]:
        t, h, r, rot, s = ln.split(",")
        rows.append(f"{t},{h},{r},{float(rot) / 60.0:.17g},{s}")
    p = tmp_path / "b.csv"
    p.write_text("\n".join(rows) + "\n")
    res = ingest_file(p, cargo_vessel(), TrialMeta())
    _check(res, trial)
    assert res.frame["timestamp"].iloc[0].timestamp() == 0.0  # t_s has no absolute epoch


def test_bridgelog_eu(tmp_path, trial):
    p = tmp_path / "eu.csv"
    p.write_bytes(bridgelog_eu(trial).encode("utf-8"))
    res = ingest_file(p, cargo_vessel(), TrialMeta(format="bridgelog_eu"))
    assert res.source_format == "bridgelog_eu" and res.warnings == []
    _check(res, trial)  # rudder positive to port in the file, ours after sign = -1


def test_format_files_load():
    names = sorted(p.stem for p in FORMATS_DIR.glob("*.toml"))
    assert {"bridgelog_eu", "marin_kvlcc2"} <= set(names)
    for n in names:
        assert load_format(n).name == n
    eu = load_format("bridgelog_eu")
    assert eu.columns["rudder"].sign == -1 and eu.decimal == "," and eu.skip_lines == 2


NEW_LOGGER = """
name = "acme_rad"
delimiter = "whitespace"
skip_lines = 1
header = false
[time]
column = 0
unit = "s"
epoch = "2026-03-02T10:00:00Z"
[columns.heading]
position = 1
unit = "rad"
[columns.rudder]
position = 2
unit = "rad"
[columns.yaw_rate]
position = 3
unit = "rad/s"
[columns.stw]
position = 4
unit = "m/s"
"""


def test_new_logger_is_one_toml_file(tmp_path, trial):
    fmt = tmp_path / "formats"
    fmt.mkdir()
    (fmt / "acme_rad.toml").write_text(NEW_LOGGER)
    rows = ["# ACME logger, SI units"]
    for i in range(trial.t.size):
        rows.append(f"{trial.t[i]:.2f}\t{np.radians(trial.heading[i]):.17g}  {np.radians(trial.rudder[i]):.17g}"
                    f"\t{np.radians(trial.rot[i] / 60):.17g}\t{trial.sog_kn[i] * KNOT:.17g}")
    p = tmp_path / "x.dat"
    p.write_text("\n".join(rows) + "\n")
    res = ingest_file(p, cargo_vessel(), TrialMeta(format="acme_rad"), formats_dir=fmt)
    f = res.frame
    assert res.source_format == "acme_rad"
    assert f["timestamp"].iloc[0].timestamp() == pytest.approx(EPOCH_2026)
    np.testing.assert_allclose(np.mod(f["heading_deg"], 360.0), trial.heading, atol=1e-9)
    np.testing.assert_allclose(f["rudder_deg"], trial.rudder, atol=1e-9)
    np.testing.assert_allclose(f["speed_mps"], f["stw_mps"])


@pytest.mark.parametrize("edit,match", [
    (lambda s: s.replace('delimiter = "whitespace"', 'delimiter = "tabs"'), r"field 'delimiter'"),
    (lambda s: s.replace('unit = "rad/s"', 'unit = "kn"'), r"field 'columns.yaw_rate.unit'.*does not fit"),
    (lambda s: s.replace('[columns.rudder]\nposition = 2\nunit = "rad"', ''), r"columns.rudder"),
    (lambda s: s.replace('column = 0\nunit = "s"', 'column = 0'), r"field 'time'.*exactly one"),
    (lambda s: s + "\ncolour = 1\n", r"unknown key"),
])
def test_bad_format_file_names_the_key(tmp_path, trial, edit, match):
    fmt = tmp_path / "formats"
    fmt.mkdir()
    (fmt / "acme_rad.toml").write_text(edit(NEW_LOGGER))
    p = tmp_path / "x.dat"
    p.write_text("0 0 0 0 0\n")
    with pytest.raises(TrialDataError, match=match) as exc:
        ingest_file(p, cargo_vessel(), TrialMeta(format="acme_rad"), formats_dir=fmt)
    assert exc.value.reason == "bad_format_file"


def test_unknown_format_name(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a;b\n")
    with pytest.raises(TrialDataError, match=r"format file not found.*bridgelog_eu") as exc:
        ingest_file(p, cargo_vessel(), TrialMeta(format="nope"))
    assert exc.value.reason == "bad_format_file"
