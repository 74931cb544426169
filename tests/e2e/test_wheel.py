"""The installed package, not the checkout: build the wheel, install it in a fresh venv and run
the committed sample from a folder that holds nothing of the repository (issue #10 item 6).

The truth is the checkout's own run of the same sample (the session fixture ``sample_run``):
the wheel must give the same trials and the same K, T, on a local pool and on Dask workers
started from the venv. Before sql/ and schemas/ were package data, ``run`` failed there with
``CatalogException: schema_meta`` and ``query --list`` printed nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import duckdb
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_trials"
# what a wheel must hold: every module of the package and every file of its data folders
SHIPPED = {"pipeline/seatrial": "seatrial"}

pytestmark = pytest.mark.slow  # about 30 s: a wheel build, two pipeline runs, a Dask cluster


def _source_files() -> set[str]:
    """Wheel paths of the files the checkout has in pipeline/seatrial/ (sql/ and schemas/ included)."""
    names = set()
    for folder, prefix in SHIPPED.items():
        for p in (REPO / folder).rglob("*"):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc":
                names.add(f"{prefix}/{p.relative_to(REPO / folder).as_posix()}")
    return names


def _estimates(db: Path) -> list[tuple]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute('SELECT vessel_id, trial_id, method, status, round("K", 9), round("T", 6) '
                           "FROM kt_estimates ORDER BY ALL").fetchall()
    finally:
        con.close()


def _count(db: Path, table: str) -> int:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(f"SELECT count(*) FROM {table}").fetchone()[0]
    finally:
        con.close()


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    """(venv python, wheel path): the wheel built from a copy of the source (so the build
    needs only what it ships), installed with --no-deps into a new venv that reuses this
    environment's dependencies through a .pth file (not the checkout: the editable finder's
    own .pth is not processed from a path added that way)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for folder in SHIPPED:
        shutil.copytree(REPO / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):   # the long description and the licence file
        shutil.copy2(REPO / name, src / name)
    dist = tmp / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "--no-index", "-w", str(dist), str(src)], check=True, cwd=tmp)
    (wheel,) = dist.glob("seatrial-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    vpy = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(vpy), "install", "-q", "--no-deps",
                    "--no-index", str(wheel)], check=True, cwd=tmp)
    site = subprocess.run([str(vpy), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    deps = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (Path(site) / "_seatrial_test_deps.pth").write_text("".join(f"{d}\n" for d in deps))
    return vpy, wheel


@pytest.fixture()
def elsewhere(tmp_path):
    """A working folder with a copy of the sample archive and nothing else of the repo; the
    environment of the venv's commands (no PYTHONPATH)."""
    work = tmp_path / "elsewhere"
    shutil.copytree(SAMPLE, work / "trials")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return work, env


def test_wheel_holds_every_module_and_data_file(wheel_venv):
    _, wheel = wheel_venv
    with zipfile.ZipFile(wheel) as z:
        names = [n for n in z.namelist() if not n.startswith("seatrial-")]
    assert len(names) == len(set(names)), "a file is in the wheel twice"
    expected = _source_files()
    assert {n for n in expected if n.startswith("seatrial/sql/schema/")}, "no schema DDL found in sql/schema"
    # the report's, the digest's and `seatrial trace`'s statements (issue #20): without them the
    # installed run fails at its report
    report_sql = {n for n in expected if n.startswith("seatrial/sql/report/")}
    assert report_sql, "no statement found in sql/report"
    assert report_sql <= set(names), f"sql/report/ left out of the wheel: {sorted(report_sql - set(names))}"
    missing, extra = expected - set(names), set(names) - expected
    assert not missing, (f"left out of the wheel: {sorted(missing)} (pyproject.toml: [tool.setuptools] "
                         f"packages / package-data)")
    assert not extra, f"in the wheel but not in the checkout: {sorted(extra)}"


def test_installed_wheel_runs_the_sample_from_another_folder(wheel_venv, elsewhere, sample_run):
    vpy, _ = wheel_venv
    work, env = elsewhere
    exe = vpy.parent / "seatrial"

    def seatrial(*args, timeout=300):
        return subprocess.run([str(exe), *args], cwd=work, env=env, capture_output=True, text=True,
                              timeout=timeout)

    # the seatrial that runs is the wheel's, on the driver and on a Dask worker started from the venv
    probe = work.parent / "probe.py"
    probe.write_text(
        "import json, seatrial, seatrial.common.resources as r\n"
        "from dask.distributed import Client, LocalCluster\n"
        "if __name__ == '__main__':\n"
        "    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,\n"
        "                      silence_logs=40) as c, Client(c) as cl:\n"
        "        w = list(cl.run(lambda: __import__('seatrial').__file__).values())\n"
        "    print(json.dumps({'driver': seatrial.__file__, 'sql': str(r.SQL_DIR), 'workers': w}))\n")
    where = subprocess.run([str(vpy), str(probe)], cwd=work, env=env, capture_output=True, text=True,
                           timeout=120)
    assert where.returncode == 0, where.stderr
    where = json.loads(where.stdout.strip().splitlines()[-1])
    venv = vpy.parent.parent
    for path in [where["driver"], where["sql"], *where["workers"]]:
        assert Path(path).is_relative_to(venv), f"{path} is not the wheel's (venv {venv})"
    assert len(where["workers"]) == 1

    reference = _estimates(sample_run[0] / "fleet.duckdb")  # the checkout's run of the same sample
    assert reference and any(r[3] == "ok" for r in reference)

    r = seatrial("run", "trials", "--out", "out", "--no-progress", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    assert _count(work / "out" / "fleet.duckdb", "trials") == _count(sample_run[0] / "fleet.duckdb", "trials") > 0
    assert _estimates(work / "out" / "fleet.duckdb") == reference

    r = seatrial("query", "--list", "--out", "out")
    assert r.returncode == 0, r.stderr
    listed = {line.split()[0] for line in r.stdout.splitlines() if line.strip()}
    assert listed == {p.stem for p in (REPO / "pipeline" / "seatrial" / "sql" / "queries").glob("*.sql")}

    r = seatrial("run", "trials", "--out", "out_dask", "--executor", "dask", "--workers", "1",
                 "--no-progress", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    assert _estimates(work / "out_dask" / "fleet.duckdb") == reference

    helptext = seatrial("--help").stdout
    if "--version" in helptext:
        r = seatrial("--version")
        assert r.returncode == 0 and "0." in r.stdout, r.stdout + r.stderr
        from seatrial import __version__

        assert __version__ in r.stdout
    # else: `seatrial --version` is helper ops' part of issue #10 item 6 and not on this branch yet


def test_wheel_metadata_describes_the_project(wheel_venv):
    """Issue #24 item 10: the wheel's METADATA has the README as its long description (markdown),
    the licence (expression and file), the project URLs and classifiers (before: none of them)."""
    from email.parser import Parser

    _, wheel = wheel_venv
    with zipfile.ZipFile(wheel) as z:
        meta_name = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        meta = Parser().parsestr(z.read(meta_name).decode("utf-8"))
        licences = [n for n in z.namelist() if "/licenses/" in n]
    assert meta["Description-Content-Type"] == "text/markdown"
    body = meta.get_payload()
    assert body.strip().startswith("# seatrial") and "## The two commands" in body
    assert meta["License-Expression"] == "MIT" and any(n.endswith("/LICENSE") for n in licences), licences
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert {"Homepage", "Documentation", "Source", "Issues"} <= set(urls)
    assert all(u.startswith("https://") for u in urls.values()), urls
    classifiers = meta.get_all("Classifier")
    assert "Programming Language :: Python :: 3.11" in classifiers and len(classifiers) >= 5
    assert meta["Requires-Python"] == ">=3.11"
