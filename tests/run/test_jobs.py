"""The driver–worker contract (seatrial.run.jobs): the vessel phase's trials are named,
frozen VesselTrial records built from the database, picklable, and read by name in the worker.

The truth is the sample database itself (tables trials, zigzag_characteristics, kt_estimates
of the session's run of sample_trials/), read here by plain SQL."""

from __future__ import annotations

import dataclasses
import pickle
import shutil

import pytest

from seatrial.report import trace_write
from seatrial.report.traces import TRACE_FLAGGED
from seatrial.run import driver
from seatrial.run.jobs import RunOptions, VesselJob, VesselTrial
from seatrial.run.worker import process_vessel
from seatrial.store import db
from seatrial.vessel import Vessel


def _vessel_jobs(out):
    con = db.connect(out / db.DB_NAME, read_only=True)
    try:
        cur = con.execute("SELECT * FROM vessels ORDER BY vessel_id")
        cols = [d[0] for d in cur.description]
        vessels = [Vessel.from_row(dict(zip(cols, r))) for r in cur.fetchall()]
        opts = RunOptions(archive=out, out=out)
        jobs = {v.id: driver._vessel_job(con, v, out, opts, changed={(v.id, "x")}) for v in vessels}
        trials = con.execute("SELECT vessel_id, trial_id, normalized_path, warnings FROM trials "
                             "WHERE in_archive ORDER BY vessel_id, trial_id").fetchall()
        imo = {(v, t): p for v, t, p in con.execute(
            "SELECT vessel_id, trial_id, imo_pass FROM zigzag_characteristics").fetchall()}
        n_kt = dict(((v, t), n) for v, t, n in con.execute(
            "SELECT vessel_id, trial_id, count(*) FROM kt_estimates GROUP BY ALL").fetchall())
    finally:
        con.close()
    return jobs, trials, imo, n_kt


def test_vessel_jobs_carry_named_trials_that_match_the_database(sample_run):
    out, _ = sample_run
    jobs, trials, imo, n_kt = _vessel_jobs(out)
    assert jobs and any(imo.get(k) is False for k in imo), "the sample has a failed IMO check"
    got = {(vid, t.trial_id): t for vid, job in jobs.items() for t in job.trials}
    assert sorted(got) == [(v, t) for v, t, _, _ in trials]
    for v, t, rel, warnings in trials:
        trial = got[(v, t)]
        assert isinstance(trial, VesselTrial)
        assert trial.normalized_path == rel
        assert trial.imo_pass is (imo.get((v, t)) is not False)
        assert trial.warnings == tuple(w for w in (warnings or "").split("; ") if w)
        assert len(trial.kt_rows) == n_kt.get((v, t), 0)
        assert trial.changed is False
        with pytest.raises(dataclasses.FrozenInstanceError):
            trial.changed = True  # type: ignore[misc]
    job = next(iter(jobs.values()))
    assert pickle.loads(pickle.dumps(job)) == job  # it crosses to a worker process


def test_process_vessel_reads_the_trials_by_name(sample_run, tmp_path):
    """Under --traces flagged, exactly the trial marked imo_pass=False (no warnings, no gap
    step) gets a trace; the others, marked clean, get none."""
    src, _ = sample_run
    jobs, *_ = _vessel_jobs(src)
    vid, job = min(((v, j) for v, j in jobs.items() if len(j.trials) >= 2), key=lambda vj: len(vj[1].trials))
    out = tmp_path / "out"
    shutil.copytree(src / "normalized", out / "normalized")
    clean = tuple(dataclasses.replace(t, imo_pass=True, warnings=(), changed=True) for t in job.trials)
    flagged = dataclasses.replace(clean[0], imo_pass=False)
    job = VesselJob(vessel=job.vessel, out_dir=str(out), trials=(flagged,) + clean[1:],
                    trace_policy=TRACE_FLAGGED, run_gaps=False)
    res = process_vessel(job)
    assert sorted(res.traces) == [flagged.trial_id], res.warnings
    assert (out / res.traces[flagged.trial_id]).is_file()
    assert res.vessel_id == vid


def test_a_vessel_job_without_gaps_or_traces_reads_no_parquet(sample_run, tmp_path, monkeypatch):
    """--no-gaps --traces none: the vessel step needs only the K/T rows the job carries, so it
    does not reload the normalized Parquet (it had read every file of the vessel again, about
    3 worker-s per 1000 trials, to drop it). It gives the criterion and weighting rows of the
    same job run where the files are reloaded (for the traces); a file that is gone is still
    told, by name, as the reloading job tells it."""
    from seatrial.run import worker

    src, _ = sample_run
    jobs, *_ = _vessel_jobs(src)
    vid, job = max(jobs.items(), key=lambda vj: len(vj[1].trials))
    full = tmp_path / "full"
    shutil.copytree(src / "normalized", full / "normalized")
    ref = process_vessel(dataclasses.replace(job, out_dir=str(full), trace_policy=TRACE_FLAGGED, run_gaps=False))
    assert not any("cannot reload" in w for w in ref.warnings), ref.warnings

    reads = []
    real = worker.stored_detection
    monkeypatch.setattr(worker, "stored_detection", lambda *a, **k: reads.append(a) or real(*a, **k))
    res = process_vessel(dataclasses.replace(job, out_dir=str(full), trace_policy="none", run_gaps=False))
    assert reads == [] and res.warnings == []
    assert res.tables["criterion"] and res.tables["criterion"] == ref.tables["criterion"]
    assert res.tables["weighting_factors"] == ref.tables["weighting_factors"]

    lost = job.trials[0]
    (full / lost.normalized_path).unlink()
    res = process_vessel(dataclasses.replace(job, out_dir=str(full), trace_policy="none", run_gaps=False))
    assert reads == [] and res.tables["criterion"] == ref.tables["criterion"]
    (warning,) = res.warnings
    assert warning.startswith(f"{lost.trial_id}: cannot reload for vessel-level steps: normalized Parquet missing")
    assert str(lost.normalized_path) in warning


def test_a_failing_vessel_step_is_a_warning_and_the_others_run(sample_run, tmp_path, monkeypatch):
    """The vessel-level steps of process_vessel fail one by one: the criterion, the model gaps and
    a trace each become a warning naming the step and the error, the later steps still run and
    each step is timed; a trace that cannot be written (a full disk) fails the vessel."""
    import seatrial.criterion as criterion
    import seatrial.gaps as gaps
    from seatrial.common.errors import OutputWriteError

    src, _ = sample_run
    jobs, *_ = _vessel_jobs(src)
    vid, job = min(((v, j) for v, j in jobs.items() if len(j.trials) >= 2), key=lambda vj: len(vj[1].trials))
    out = tmp_path / "out"
    shutil.copytree(src / "normalized", out / "normalized")
    job = dataclasses.replace(job, out_dir=str(out), trace_policy="all", run_gaps=True,
                              trials=tuple(dataclasses.replace(t, changed=True) for t in job.trials))

    def fail(exc):
        def raise_(*_a, **_k):
            raise exc
        return raise_

    monkeypatch.setattr(criterion, "vessel_criterion", fail(RuntimeError("no criterion")))
    monkeypatch.setattr(gaps, "vessel_gaps", fail(ValueError("no gaps")))
    first = job.trials[0].trial_id
    real_write = trace_write.write_trace
    monkeypatch.setattr(trace_write, "write_trace", lambda path, **kw: (
        fail(RuntimeError("no trace"))() if first in str(path) else real_write(path, **kw)))
    res = process_vessel(job)
    assert res.warnings[:2] == ["criterion failed: RuntimeError: no criterion", "model gaps failed: ValueError: no gaps"]
    assert res.warnings[2:] == [f"{first}: trace failed: RuntimeError: no trace"]
    assert "criterion" not in res.tables and "model_gaps" not in res.tables and res.narrative == ""
    assert sorted(res.traces) == sorted(t.trial_id for t in job.trials[1:])
    assert set(res.timings) == {"vessel_criterion", "gaps", "traces"} and all(v >= 0 for v in res.timings.values())

    monkeypatch.setattr(trace_write, "write_trace", fail(OutputWriteError("disk full")))
    with pytest.raises(OutputWriteError, match="disk full"):
        process_vessel(job)
