"""bench/results.json (issue #14 item 6): a bench run writes every figure with the commit and
the core counts, atomically. A tiny in-process run with stand-in bench modules (the real ones
take minutes); the truth is git itself (`git rev-parse HEAD`) and the OS (os.cpu_count,
os.sched_getaffinity)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench import __main__ as bench_main
from bench import results

REPO = Path(__file__).resolve().parents[2]


def _tiny(quick: bool = False):
    return [results.figure("tiny.time", 0.25, "s", clock="process CPU"),
            results.figure("tiny.rate", float("nan"), "fraction", n=3),
            results.ratio("tiny.speedup", 3.0, 1.5, "tiny.baseline", "s"),
            results.figure("tiny.quick", quick, "flag")]


def _broken(quick: bool = False):
    raise RuntimeError("boom")


def _git_head() -> str:
    if shutil.which("git") is None:
        pytest.skip("git is not installed: no commit to compare with")
    p = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"not a git checkout ({p.stderr.strip()})")
    return p.stdout.strip()


def test_run_writes_figures_with_commit_and_cores(tmp_path):
    out = tmp_path / "sub" / "results.json"
    mods = {"tiny": SimpleNamespace(main=_tiny), "broken": SimpleNamespace(main=_broken)}
    doc = bench_main.run(["tiny", "broken"], quick=True, out=out, modules=mods)
    on_disk = json.loads(out.read_text())  # strict JSON: NaN was written as null
    assert on_disk == doc
    assert on_disk["schema"] == results.SCHEMA
    assert on_disk["commit"] == _git_head()
    assert isinstance(on_disk["dirty"], bool)
    assert on_disk["cpu_count"] == os.cpu_count()
    assert on_disk["cpu_usable"] == len(os.sched_getaffinity(0))
    assert on_disk["quick"] is True
    # the failing bench is recorded, the other one still written
    assert set(on_disk["benches"]) == {"tiny"}
    assert on_disk["failed"] == {"broken": "RuntimeError: boom"}
    figs = {f["name"]: f for f in on_disk["benches"]["tiny"]["figures"]}
    assert set(figs) == {"tiny.time", "tiny.rate", "tiny.speedup", "tiny.quick"}
    for f in figs.values():
        assert {"name", "value", "unit"} <= set(f)
    assert figs["tiny.time"] == {"name": "tiny.time", "value": 0.25, "unit": "s", "clock": "process CPU"}
    assert figs["tiny.rate"]["value"] is None
    assert figs["tiny.speedup"]["value"] == 2.0
    assert figs["tiny.speedup"]["baseline"] == {"name": "tiny.baseline", "value": 1.5, "unit": "s"}
    assert figs["tiny.quick"]["value"] is True  # quick reached the module
    assert on_disk["benches"]["tiny"]["wall_s"] >= 0
    assert [p.name for p in out.parent.iterdir()] == ["results.json"]  # no temporary file left


def test_write_is_atomic_and_keeps_the_old_file_on_failure(tmp_path):
    out = tmp_path / "results.json"
    results.write({"a": 1}, out)
    with pytest.raises(ValueError):
        results.write({"a": float("inf")}, out)  # not JSON: nothing replaced
    assert json.loads(out.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_numpy_scalars_are_plain_json():
    np = pytest.importorskip("numpy")
    f = results.figure("x", np.float64(1.5), "s", n=np.int64(4))
    assert json.loads(json.dumps(f)) == {"name": "x", "value": 1.5, "unit": "s", "n": 4}


def test_cli_rejects_an_unknown_bench(capsys):
    with pytest.raises(SystemExit):
        bench_main.main(["nosuchbench"])
    assert "unknown bench nosuchbench" in capsys.readouterr().err


def test_bench_modules_import_lazily():
    """`python -m bench` imports a bench module only when it runs it (the test above stays fast)."""
    code = ("import sys; import bench.__main__; "
            "print(sorted(m for m in sys.modules if m.startswith('bench.')))")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "['bench.__main__', 'bench.results']"


def test_the_identify_bench_runs_against_the_current_identify():
    """The identification bench calls identify's per-method functions; when their arguments changed
    (a Scales context instead of the vessel, issue #12 item 4) `make bench` recorded the bench as
    failed and wrote no identification figure. Its quick run (< 1 s) must produce its figures."""
    from bench import bench_identify

    figs = bench_identify.main(quick=True)
    names = {f["name"] for f in figs}
    assert any(n.startswith("identify.") for n in names) and len(figs) >= 5, names


def test_the_fleet_bench_measures_the_run_not_the_bench_process():
    """bench_fleet.run_tree's peak is the run's processes' own: the wait4 ru_maxrss it once took
    folds the parent's address space in at exec (a child of a 547 MB bench process 'peaked' at
    547 MB), so a big caller made every run look big."""
    import sys

    from bench.bench_fleet import run_tree

    ballast = b"x" * (300 << 20)  # 300 MB resident in this process
    r = run_tree([sys.executable, "-c", "import time; time.sleep(0.5)"])
    assert r["rc"] == 0 and len(ballast) == 300 << 20
    assert 1 < r["peak_rss_mb"] < 100, r["peak_rss_mb"]


def test_the_benches_run_with_one_blas_thread():
    """`python -m bench` fixes one BLAS thread before any bench loads numpy: the gaps bench's
    per-vessel CPU figures are a worker's (one thread); set at bench_gaps' own import, after the
    ingest bench had loaded numpy, they counted two spinning threads (1.08 s instead of ~0.43 s)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2])
    out = subprocess.run([sys.executable, "-c", "import bench.__main__, os; "
                          "print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('OMP_NUM_THREADS'))"],
                         capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["1", "1"], out.stdout


def test_the_gaps_bench_loads_its_baseline_revision_beside_the_current_code():
    """bench_gaps.cpu_ratio times seatrial.gaps of BASE_REV against today's in one process: the old
    modules must import against today's package. The naming rule (issue #20) renamed a name they
    import (nomoto._check_uniform), which broke `make bench`'s gaps bench; OLD_NAMES gives it to
    them for the time of the import only. Skips where the clone has no history (shallow)."""
    from bench import bench_gaps

    have = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", f"{bench_gaps.BASE_REV}^{{commit}}"],
                          capture_output=True)
    if have.returncode != 0:
        pytest.skip(f"revision {bench_gaps.BASE_REV[:8]} is not in this clone (shallow?)")
    import seatrial.gaps
    import seatrial.physics.nomoto as nomoto

    old = bench_gaps.gaps_at_revision()
    assert old is not seatrial.gaps and callable(old.vessel_gaps)
    assert sys.modules["seatrial.gaps"] is seatrial.gaps  # today's modules are back
    assert not hasattr(nomoto, "_check_uniform")          # the old name was lent for the import only
