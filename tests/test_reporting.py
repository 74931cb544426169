"""Traces written by the pipeline itself (sample_trials run), read back with rerun's RrdReader."""

from __future__ import annotations

import duckdb
import numpy as np
import pandas as pd

from seatrial.report.traces import read_trace


def test_pipeline_traces_match_the_normalized_parquet(sample_run):
    out, summary = sample_run
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    rows = con.execute("SELECT t.trial_id, t.normalized_path, t.trace_path, c.imo_pass FROM trials t "
                       "LEFT JOIN zigzag_characteristics c USING (trial_id) WHERE t.trace_path IS NOT NULL "
                       "ORDER BY t.trial_id").fetchall()
    failing = {r[0] for r in con.execute("SELECT trial_id FROM zigzag_characteristics WHERE NOT imo_pass").fetchall()}
    kt = con.execute("SELECT trial_id, method FROM kt_estimates WHERE status = 'ok'").fetchall()
    gaps = con.execute("SELECT count(*) FROM model_gaps").fetchone()[0]
    con.close()
    assert rows, "the flagged policy traced nothing on the sample archive"
    assert (out / "traces" / "seatrial.rbl").is_file()  # the layout shared by all traces
    assert failing <= {r[0] for r in rows}, "every trial failing IMO must be traced (--traces flagged)"
    for trial_id, norm, trace, _imo in rows:
        frame = pd.read_parquet(out / norm)
        tr = read_trace(out / trace)
        h = tr["heading/measured"]
        assert len(h["values"]) == len(frame)
        np.testing.assert_allclose(h["values"], frame["heading_deg"].to_numpy(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(h["time"], frame["t"].to_numpy(), atol=1e-9)
        methods = {m for t, m in kt if t == trial_id}
        for m in methods:  # every identified model is drawn, with its residual
            assert f"heading/{m}" in tr and f"residual/{m}" in tr
            # models and residuals are curves at 1 Hz (traces.CURVE_HZ) on a subset of the frame's instants
            hm = np.interp(tr[f"heading/{m}"]["time"], h["time"], h["values"])
            np.testing.assert_allclose(tr[f"residual/{m}"]["values"], hm - tr[f"heading/{m}"]["values"], atol=1e-9)
        if gaps:
            assert "heading/gap_base" in tr and "heading/gap_extended" in tr
        assert len(tr["rudder/execute"]["values"]) >= 3
        assert len(tr["heading/overshoot"]["values"]) >= 3
        assert any("execute" in t for t in tr["events"]["text"])
