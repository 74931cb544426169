"""CPU of the flagged rerun traces (issue #14 item 1): the writer of this checkout against the
writer of a baseline commit, on the same trace inputs, in the same process.

The inputs are those of a run: a synthetic fleet of 15-minute 10 Hz NMEA TAG trials
(``simulate_fleet``, 20 per vessel, as the nightly run and ``bench fleet``) run with
``--traces none --no-report``, then each vessel's job (``worker.process_vessel``, gaps on,
``--traces all``) with ``trace_write.write_trace`` replaced by a recorder: the keyword arguments
``trace_data.trace_inputs`` built for every trial (models, gap simulations, events, IMO).

The baseline writer is ``pipeline/report/traces.py`` of ``BASELINE_COMMIT`` (the last commit
with the RecordingStream writer), read with ``git show`` and imported under another name
(its own imports resolve to this checkout's ``seatrial``; the writer is self-contained).
Both write every trace of the set, alternating, ``ROUNDS`` rounds; the figure is the median
CPU (``time.process_time``: every thread of the process, rerun's batcher and sink threads
too) per trace of each, and their ratio. Every trace of both is read back and compared
(``trace_content``: every entity's static and temporal columns, their component
descriptors, Arrow types and values on each timeline; row ids and chunk ids aside): the
figure ``trace_content_equal`` is 1 when every trace holds the same content, and
``trace_rerun_compare_equal`` when rerun's own ``rerun rrd compare --unordered`` finds every
pair equal.

Usage: ``python -m bench traces`` (3 vessels, about 55 traces, 5 rounds); ``--quick``: 1 vessel,
3 rounds. ``python bench/bench_traces.py [--quick]`` prints the same.
"""

from __future__ import annotations

import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: the commit whose writer is the baseline: main before the columnar writer (seatrial.report.trace_write)
BASELINE_COMMIT = "61bfee8"
PER_VESSEL = 20


def baseline_writer(commit: str = BASELINE_COMMIT):
    """``write_trace`` of ``commit``'s ``pipeline/report/traces.py`` (git show), or None when the
    repository or the commit is not there."""
    try:
        src = subprocess.run(["git", "show", f"{commit}:pipeline/report/traces.py"], cwd=REPO, check=True,
                             capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    path = Path(tempfile.mkdtemp(prefix="seatrial-bench-traces-")) / f"traces_{commit}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(f"_seatrial_traces_{commit}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.write_trace


def trace_inputs_of_a_run(root: Path, n_vessels: int, seed: int = 11) -> list[dict]:
    """The ``write_trace`` keyword arguments of every trial of a simulated fleet (module docstring)."""
    import duckdb

    from seatrial.report import trace_write
    from seatrial.run import driver, worker
    from seatrial.run.jobs import RunOptions, VesselJob
    from seatrial.sim.simulate import simulate_fleet
    from seatrial.store.db import DB_NAME
    from seatrial.vessel import Vessel

    archive, out = root / "archive", root / "out"
    simulate_fleet(archive, n_vessels, PER_VESSEL, seed, rate_hz=10.0, duration_s=900.0, formats=["nmea_tag"])
    driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", report=False))
    con = duckdb.connect(str(out / DB_NAME), read_only=True)
    try:
        cur = con.execute("SELECT * FROM vessels ORDER BY vessel_id")
        cols = [d[0] for d in cur.description]
        jobs = []
        for row in cur.fetchall():
            vessel = Vessel.from_row(dict(zip(cols, row)))
            jobs.append(VesselJob(vessel=vessel, out_dir=str(out), trials=driver._vessel_trials(con, vessel.id, set()),
                                  trace_policy="all", run_gaps=True))
    finally:
        con.close()
    captured: list[dict] = []
    real = trace_write.write_trace
    trace_write.write_trace = lambda path, **kw: captured.append(kw)
    try:
        for job in jobs:
            worker.process_vessel(job)
    finally:
        trace_write.write_trace = real
    return captured


def trace_content(path) -> dict:
    """Everything a trace holds but its row and chunk ids: ``{(entity, static): {column:
    (component descriptor metadata, Arrow type, values)}}``, temporal rows concatenated over
    the entity's chunks in the order of the ``time`` timeline (then ``utc``)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    parts: dict[tuple[str, bool], list] = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        if chunk.num_rows:
            parts.setdefault((chunk.entity_path, chunk.is_static), []).append(chunk.to_record_batch())
    out = {}
    for key, batches in parts.items():
        entry = {}
        names = sorted({n for rb in batches for n in rb.schema.names if not n.startswith("rerun.controls")})
        if key[1]:  # static: the last row is what a reader sees
            for rb in batches:
                for f in rb.schema:
                    if f.name in names:
                        entry[f.name] = (_meta(f), str(f.type), rb.column(f.name).to_pylist()[-1])
            out[key] = entry
            continue
        table = pa.Table.from_batches([rb.select(names) for rb in batches if rb.schema.names[1:] and
                                       set(names) <= set(rb.schema.names)])
        order = [n for n in ("time", "utc") if n in names]
        table = table.sort_by([(n, "ascending") for n in order]) if order else table
        fields = {f.name: f for rb in batches for f in rb.schema}
        for n in names:
            entry[n] = (_meta(fields[n]), str(table.schema.field(n).type), table.column(n).to_pylist())
        out[key] = entry
    return out


def _meta(field) -> dict:
    return {k.decode(): v.decode() for k, v in (field.metadata or {}).items() if k != b"rerun:is_sorted"}


def _same(a: dict, b: dict) -> bool:
    """Equal content (NaN equal to NaN)."""
    import math

    def eq(x, y):
        if isinstance(x, float) and isinstance(y, float):
            return x == y or (math.isnan(x) and math.isnan(y))
        if isinstance(x, (list, tuple)) and isinstance(y, (list, tuple)):
            return len(x) == len(y) and all(eq(p, q) for p, q in zip(x, y))
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
        return x == y

    return eq(a, b)


def _properties_key(content: dict) -> dict:
    """The recording's own properties (``/__properties``, name and start time: the
    RecordingStream wrote its creation time first, then the trial's; the latest is the one)."""
    return {k: v for k, v in content.items() if k[0] != "/__properties"}


def rerun_compare(a, b) -> bool | None:
    """rerun's own verdict on two .rrd files (``rerun rrd compare --unordered
    --ignore-chunks-without-components``: entities, descriptors, timelines, values; row ids
    aside), or None without the rerun CLI."""
    from seatrial.report.traces import viewer_command

    cmd = viewer_command(a)[:-1]
    if len(cmd) != 1 or not Path(cmd[0]).is_file():
        return None
    return subprocess.run(cmd + ["rrd", "compare", "--unordered", "--ignore-chunks-without-components", str(a),
                                 str(b)], capture_output=True).returncode == 0


def _time_writes(write, kwargs: list[dict], folder: Path, tag: str) -> float:
    t0 = time.process_time()
    for i, kw in enumerate(kwargs):
        write(folder / f"{tag}{i}.rrd", **kw)
    return (time.process_time() - t0) / len(kwargs)


def main(quick: bool = False) -> list[dict]:
    """Print the measurement (module docstring) and return it as bench.results figures."""
    from bench import results
    from seatrial.report.trace_write import write_trace

    n_vessels, rounds = (1, 3) if quick else (3, 5)
    old = baseline_writer()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        kwargs = trace_inputs_of_a_run(tmp, n_vessels)
        print(f"{len(kwargs)} traces of {n_vessels} vessel(s), 15 min at 10 Hz; baseline {BASELINE_COMMIT}: "
              f"{'found' if old else 'not found (git)'}")
        writers = {"new": write_trace} | ({"old": old} if old else {})
        for name, write in writers.items():  # warm-up: imports, caches
            write(tmp / f"warm_{name}.rrd", **kwargs[0])
        cpu = {name: [] for name in writers}
        for r in range(rounds):
            for name, write in (writers.items() if r % 2 == 0 else reversed(writers.items())):
                cpu[name].append(_time_writes(write, kwargs, tmp, name))
        med = {name: statistics.median(v) for name, v in cpu.items()}
        for name, v in cpu.items():
            print(f"  {name}: CPU per trace {med[name] * 1e3:.2f} ms (rounds: "
                  f"{', '.join(f'{x * 1e3:.2f}' for x in v)})")
        figs = [results.figure("trace_cpu_ms", med["new"] * 1e3, "ms", n=len(kwargs), rounds=rounds,
                               note="time.process_time per trace, median of rounds")]
        if old:
            equal = all(_same(_properties_key(trace_content(tmp / f"new{i}.rrd")),
                              _properties_key(trace_content(tmp / f"old{i}.rrd"))) for i in range(len(kwargs)))
            verdicts = [rerun_compare(tmp / f"old{i}.rrd", tmp / f"new{i}.rrd") for i in range(len(kwargs))]
            rerun_equal = None if None in verdicts else all(verdicts)
            print(f"  rerun rrd compare: {'not available' if rerun_equal is None else rerun_equal}")
            sizes = [(tmp / f"new{i}.rrd").stat().st_size / (tmp / f"old{i}.rrd").stat().st_size
                     for i in range(len(kwargs))]
            print(f"  old/new CPU {med['old'] / med['new']:.2f}x; same content: {equal}; "
                  f"file size new/old {statistics.median(sizes):.3f}")
            figs += [results.ratio("trace_cpu_old_over_new", med["old"] * 1e3, med["new"] * 1e3, "trace_cpu_ms", "ms",
                                   n=len(kwargs), rounds=rounds, baseline_commit=BASELINE_COMMIT),
                     results.figure("trace_cpu_ms_baseline", med["old"] * 1e3, "ms", baseline_commit=BASELINE_COMMIT),
                     results.figure("trace_content_equal", int(equal), "bool", n=len(kwargs)),
                     results.figure("trace_rerun_compare_equal", None if rerun_equal is None else int(rerun_equal),
                                    "bool", n=len(kwargs), note="rerun rrd compare --unordered"),
                     results.figure("trace_size_new_over_old", statistics.median(sizes), "x")]
        return figs


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
