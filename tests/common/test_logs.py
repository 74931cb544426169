"""Logs for a nightly job (issue #13 item 4): -v / -q, warnings on stderr, --log-format json.

The warning is a real one: a trial's normalized Parquet is lost between two runs (and a
sibling trial changed): the second run rebuilds the lost one from its source and says so
("rebuilt from its source", issue #26; it had warned "cannot reload for vessel-level steps").
"""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
import sys

import pytest
from helpers import small_archive
from typer.testing import CliRunner

from seatrial.cli import app
from seatrial.common import logs
from seatrial.run.jobs import RunOptions

runner = CliRunner()
VID, LOST, CHANGED = "ship0", "ship0_zz10_s", "ship0_zz20_p"
WARNING = "rebuilt from its source"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    from seatrial.run import driver

    root = tmp_path_factory.mktemp("logs")
    small_archive(root / "arch", n_vessels=1, seed=5, course_keeping=False)
    small_archive(root / "other", n_vessels=1, seed=6, course_keeping=False)  # a changed 20/20 log
    summary = driver.run(RunOptions(archive=root / "arch", out=root / "out", executor="serial",
                                           traces="none", gaps=False, report=False))
    assert summary.ingested == 2 and not summary.warnings
    return root


@pytest.fixture
def broken(base, tmp_path):
    """A copy of the run whose next run warns: LOST's Parquet gone, CHANGED's log changed."""
    arch, out = tmp_path / "arch", tmp_path / "out"
    shutil.copytree(base / "arch", arch)
    shutil.copytree(base / "out", out)
    (lost,) = (out / "normalized").rglob(f"*{LOST}*.parquet")
    lost.unlink()
    shutil.copyfile(base / "other" / VID / f"{CHANGED}.log", arch / VID / f"{CHANGED}.log")
    return arch, out


def _run(*args):
    return runner.invoke(app, [*args])


def _cmd(arch, out, *extra):
    return ["run", str(arch), "--out", str(out), "--no-progress", "--traces", "none", "--no-gaps",
            "--no-report", *extra]


def test_warnings_go_to_stderr_not_stdout(broken):
    arch, out = broken
    res = _run(*_cmd(arch, out))
    assert res.exit_code == 0, res.stderr
    assert WARNING not in res.stdout  # stdout: the tables only
    lines = [ln for ln in res.stderr.splitlines() if WARNING in ln]
    assert len(lines) == 1 and lines[0].startswith(f"warning: {VID}: {LOST}: ")
    assert "files:" in res.stdout or "ingested" in res.stdout


def test_global_quiet_and_run_quiet_hide_warnings(broken, tmp_path):
    arch, out = broken
    shutil.copytree(out, tmp_path / "out2")
    for args in (["-q", *_cmd(arch, out)], _cmd(arch, tmp_path / "out2", "-q")):
        res = _run(*args)
        assert res.exit_code == 0, res.stderr
        assert res.stderr == ""
        (line,) = res.stdout.splitlines()  # the one-line result
        assert "2 ingested" in line


def test_verbose_logs_run_start_end_and_vessels(broken):
    arch, out = broken
    res = _run("-v", *_cmd(arch, out))
    assert res.exit_code == 0, res.stderr
    err = res.stderr
    assert "run " in err and " done: 2 ingested, 0 rejected, 3 unchanged" in err
    assert f"vessel {VID} analysed" in err
    assert WARNING in err
    assert "debug:" not in err


def test_json_log_format_every_stderr_line_is_an_object(broken):
    arch, out = broken
    proc = subprocess.run([sys.executable, "-m", "seatrial", "--log-format", "json", "-v", *_cmd(arch, out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines
    objs = [json.loads(ln) for ln in lines]  # every line parses
    for o in objs:
        assert {"time", "level", "message", "logger"} <= set(o)
        assert o["time"].endswith("Z") and o["level"] in ("debug", "info", "warning", "error", "critical")
    (warn,) = [o for o in objs if WARNING in o["message"]]
    assert warn["level"] == "warning" and warn["vessel"] == VID
    (done,) = [o for o in objs if " done: " in o["message"]]
    assert done["ingested"] == 2 and done["unchanged"] == 3 and done["exit_code"] == 0
    assert WARNING not in proc.stdout


def test_json_errors_are_json_too(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "seatrial", "--log-format", "json", "run", str(tmp_path / "nope"),
                           "--out", str(tmp_path / "o"), "--no-progress"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 1
    (obj,) = [json.loads(ln) for ln in proc.stderr.splitlines()]
    assert obj["level"] == "error" and "nope" in obj["message"]


def test_bad_log_format_is_a_usage_error():
    res = _run("--log-format", "xml", "query", "--list")
    assert res.exit_code == 2 and "--log-format" in res.stderr


def test_configure_levels():
    try:
        assert logs.configure(quiet=True).quiet
        assert logging.getLogger("seatrial.x").getEffectiveLevel() == logging.ERROR
        logs.configure(verbosity=1)
        assert logging.getLogger("seatrial.x").getEffectiveLevel() == logging.INFO
        assert logging.getLogger("duckdb").getEffectiveLevel() == logging.WARNING  # others stay quiet
        logs.configure(verbosity=2)
        assert logging.getLogger("seatrial.x").getEffectiveLevel() == logging.DEBUG
        with pytest.raises(ValueError, match="`fmt`.*'xml'"):
            logs.configure(fmt="xml")
        handlers = [h for h in logging.getLogger().handlers if getattr(h, "_seatrial", False)]
        assert len(handlers) == 1  # configuring again replaces, never stacks
    finally:
        logs.configure()


def test_json_formatter_fields():
    rec = logging.LogRecord("seatrial.t", logging.WARNING, __file__, 1, "a\nb %s", ("c",), None)
    rec.vessel, rec.trial = "v1", "t/1"
    line = logs.JsonFormatter().format(rec)
    assert "\n" not in line
    obj = json.loads(line)
    assert obj["message"] == "a\nb c" and obj["vessel"] == "v1" and obj["trial"] == "t/1"
    assert obj["level"] == "warning" and obj["logger"] == "seatrial.t"
