"""Issue #21 on the real records it came from, run blind as a user would (format file from the
archive-independent ``--formats``, no sidecar kind or angles): the Esso Osaka 3 m pond model
(../shared/data/esso_osaka_3m: 9 zigzags and 15 turning tests in one folder, hand-steered
accelerating approaches, the rudder back to midships and the propeller stopped at the end) and
the 3.6 m USV (../shared/data/usv_zigzag30: a 30/30 that starts in the middle of the zigzag).

Truths: the raw CSV columns read here with pandas (the rudder step of the first execute, the
heading there), the data sets' READMEs (which files are zigzags, which turning tests), and the
whole-record output-error fit of the USV record (its K, T, delta_r before the segmentation).
"""

from __future__ import annotations

import math
import shutil

import duckdb
import numpy as np
import pandas as pd
import pytest

from seatrial import identify
from seatrial.ingest import ingest_file
from seatrial.run import driver
from seatrial.run.jobs import RunOptions
from seatrial.vessel import TrialMeta, load_vessel

ESSO = "esso_osaka_3m"
USV = "usv_zigzag30"
#: first side of each pond zigzag (the sign of its first rudder plateau in delta_rudder)
FIRST_SIDE = {"13_04_24": "starboard", "13_14_21": "starboard", "13_22_52": "starboard", "13_29_19": "starboard",
              "13_42_53": "starboard", "13_50_28": "port", "13_57_45": "starboard", "14_03_39": "port",
              "14_10_05": "starboard"}


def _tables(out):
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        return {t: con.execute(f"SELECT * FROM {t}").df() for t in
                ("trials", "kt_estimates", "zigzag_characteristics", "zigzag_periods", "record_stretches", "criterion")}
    finally:
        con.close()


@pytest.fixture(scope="module")
def pond(shared_data, tmp_path_factory):
    data = shared_data(ESSO)
    root = tmp_path_factory.mktemp("pond")
    formats = root / "formats"
    formats.mkdir()
    shutil.copy(data / "frt_esso.toml", formats / "frt_esso.toml")  # what the user has: the file beside the data
    summary = driver.run(RunOptions(archive=data / "archive", out=root / "out", executor="serial",
                                           traces="none", gaps=False, report=False, formats=formats))
    return data, summary, _tables(root / "out")


def _raw(data, trial_id: str) -> pd.DataFrame:
    return pd.read_csv(data / "archive" / "esso-osaka-3m" / f"{trial_id}.csv")


@pytest.mark.shared_data(ESSO)
def test_pond_run_blind_passes_every_data_check(pond):
    _, summary, tables = pond
    assert summary.failed_checks == [] and summary.rejected == 0 and summary.ingested == 24
    assert len(tables["trials"]) == 24  # one manoeuvre per file: the files' own ids


@pytest.mark.shared_data(ESSO)
def test_every_pond_turning_test_is_a_turning_test(pond):
    _, _, tables = pond
    trials = tables["trials"].set_index("trial_id")
    turns = [t for t in trials.index if t.startswith("turn")]
    assert len(turns) == 15 and set(trials.loc[turns, "kind"]) == {"turning"}
    # never K/T, J or a zigzag's rows
    for table in ("kt_estimates", "zigzag_characteristics", "zigzag_periods", "criterion"):
        assert not set(tables[table]["trial_id"].dropna()) & set(turns), table


@pytest.mark.shared_data(ESSO)
def test_every_pond_zigzag_is_an_x_x_from_the_rudders_first_move_to_its_plateau(pond):
    data, _, tables = pond
    trials = tables["trials"].set_index("trial_id")
    ch = tables["zigzag_characteristics"].set_index("trial_id")
    zz = sorted(t for t in trials.index if t.startswith("zigzag"))
    assert len(zz) == 9 and set(trials.loc[zz, "kind"]) == {"zigzag"}
    for tid in zz:
        raw = _raw(data, tid)
        d = np.rad2deg(raw["delta_rudder [rad]"].to_numpy())
        amp = float(np.nanpercentile(np.abs(d), 95))
        row = trials.loc[tid]
        assert row["rudder_nominal_deg"] == row["trigger_nominal_deg"] == round(amp / 5) * 5, tid  # X/X
        assert row["first_side"] == FIRST_SIDE[tid[-8:]], tid
        # the first execute: where the rudder starts its move to the first plateau (the logged rudder
        # steps there in one sample), not the hand-steered approach
        t = raw["t [s]"].to_numpy()
        jumps = np.nonzero((np.abs(np.diff(d)) >= 5.0) & (np.abs(d[1:]) >= 0.8 * amp))[0]
        step = int(jumps[0]) + 1  # the first one-sample step of the logged rudder onto a plateau
        t_ex = row["record_t0_s"] + ch.loc[tid, "t_first_execute_s"]
        assert t[step - 1] - 0.35 <= t_ex <= t[step] + 1e-6, (tid, t_ex, t[step])
        # the first overshoot is about the heading at that execute (a short window before it)
        psi = np.rad2deg(np.unwrap(raw["psi_hat [rad]"].to_numpy()))
        ok = np.isfinite(t) & np.isfinite(psi)
        psi_ex = float(np.interp(t_ex, t[ok], psi[ok]))
        assert ((ch.loc[tid, "psi0_deg"] - psi_ex + 180.0) % 360.0 - 180.0) == pytest.approx(0.0, abs=0.6), tid
        assert ch.loc[tid, "base_course_from"] in ("approach", "execute")
        assert abs(ch.loc[tid, "imo_first_overshoot_deg"]) < 25.0, tid  # was -14 to 30 deg off (issue #21)


@pytest.mark.shared_data(ESSO)
def test_no_pond_estimate_is_absurd_or_beyond_its_methods_accuracy(pond):
    _, summary, tables = pond
    kt = tables["kt_estimates"]
    ok = kt[kt["status"] == "ok"]
    assert len(ok) >= 9  # each zigzag gives some estimate
    assert ((ok["K_prime"] > 0.05) & (ok["K_prime"] < 10.0) & (ok["T_prime"] > 0.1)).all()
    ratio = (ok["K_prime"] / ok["T_prime"]) / ok["kt_ratio_predicted"]
    assert ((ratio > 0.1) & (ratio < 10.0)).all()
    for tid, g in ok.groupby("trial_id"):
        by = g.set_index("method")
        if {"exact_match", "output_error"} <= set(by.index):
            assert abs(by.loc["exact_match", "K"] / by.loc["output_error", "K"] - 1) <= 0.4, tid
    names = {name for name, _, _ in summary.failed_checks}
    assert not names & {"kt_methods_agree", "kt_prime_predicted", "kt_speed_units", "kt_no_hole"}
    # the speed of K', T': the measured speed at the execute (not the 60-s mean of a model at rest)
    trials = tables["trials"].set_index("trial_id")
    zz = trials[trials["kind"] == "zigzag"]
    assert (zz["approach_speed_source"] == "measured").all() and (zz["approach_speed_mps"] > 0.15).all()
    # every row of an accelerating model says so
    flagged = kt[kt["trial_id"].isin(zz.index) & (kt["status"] == "ok")]
    assert flagged["flags"].fillna("").str.contains("rose").mean() > 0.5


@pytest.mark.shared_data(ESSO)
def test_pond_stretches_show_the_hand_steering_and_the_stop(pond):
    _, _, tables = pond
    st = tables["record_stretches"]
    one = st[st["path"].str.endswith("zigzag_31-Jul-2020_13_04_24.csv")].sort_values("stretch")
    assert list(one["kind"])[:3] == ["other", "approach", "zigzag"] and list(one["kind"])[-1] == "other"
    assert one.iloc[-1]["t_end_s"] > one[one["kind"] == "zigzag"]["t_end_s"].max()  # the stop: no zigzag


# ------------------------------------------------------------------------------------------ USV

@pytest.fixture(scope="module")
def usv(shared_data, tmp_path_factory):
    data = shared_data(USV)
    out = tmp_path_factory.mktemp("usv") / "out"
    summary = driver.run(RunOptions(archive=data / "archive", out=out, executor="serial", traces="none",
                                           gaps=False, report=False))
    return data, summary, _tables(out)


@pytest.mark.shared_data(USV)
def test_usv_zigzag_is_a_30_30_about_its_centre_with_its_periods_and_no_imo_verdict(usv):
    _, summary, tables = usv
    assert summary.failed_checks == []
    (row,) = tables["trials"].to_dict("records")
    assert row["kind"] == "zigzag" and (row["rudder_nominal_deg"], row["trigger_nominal_deg"]) == (30.0, 30.0)
    (ch,) = tables["zigzag_characteristics"].to_dict("records")
    assert ch["base_course_from"] == "centre" and ch["n_periods"] == 5
    assert ch["imo_pass"] is None or (isinstance(ch["imo_pass"], float) and math.isnan(ch["imo_pass"]))
    assert "middle of the zigzag" in ch["imo_reason"]
    assert row["approach_speed_source"] == "measured"  # its SOG, not the nominal speed


@pytest.mark.shared_data(USV)
def test_usv_k_t_delta_r_are_those_of_the_whole_record_fit(usv):
    data, _, tables = usv
    path = data / "archive" / "usv-3m6" / "zigzag_30_inter_xy.csv"
    vessel = load_vessel(path.parent / "vessel.toml")
    frame = ingest_file(path, vessel, TrialMeta()).frame
    t = frame["t"].to_numpy()
    fit = identify.output_error_fit(t, frame["rudder_deg"].to_numpy(), frame["heading_deg"].to_numpy())
    oe = tables["kt_estimates"].set_index("method").loc["output_error"]
    assert oe["status"] == "ok"
    assert oe["K"] == pytest.approx(fit["K"], rel=1e-5) and oe["T"] == pytest.approx(fit["T"], rel=1e-5)
    assert oe["delta_r"] == pytest.approx(fit["delta_r"], abs=1e-4)
