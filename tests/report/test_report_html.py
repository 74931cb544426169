"""The fleet report (seatrial.report.html) loaded in a real headless Chromium.

The browser is Debian's ``chromium`` package (tests/install_browser.sh installs it; the test
skips with the reason when it is absent). It is driven over the DevTools protocol through
``--remote-debugging-pipe`` (NUL-terminated JSON on fds 3/4: standard library only, no
websocket package). Checked on the report of the session's sample_trials run:

* the page loads with no console message of level error, no uncaught exception, no log entry
  of level error (e.g. a resource that failed to load) and no request other than file:/data:
  (it opens with no network);
* every section is there (by id), with the content the database holds (rejected files, the
  IMO verdicts, the traced trials);
* every figure renders: each <figure>'s SVG has a non-zero box and a screenshot of exactly
  that box (Page.captureScreenshot with its clip) is not blank (pixel variance, ink fraction);
* every relative href/src resolves to a file on disk, every #anchor to an id.

The harness itself is checked on a page made to fail (a console error, a missing image, a
blank figure, a broken link), so a passing report is not a harness that sees nothing.
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import duckdb
import numpy as np
import pytest

from seatrial.report import fleet_data
from seatrial.report import html as fleet_report

SECTION_IDS = [sid for sid, _ in fleet_report.SECTIONS]


# --------------------------------------------------------------------------- a minimal CDP client


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """Headless Chromium with a fresh profile in tmp, driven over --remote-debugging-pipe."""

    def __init__(self, binary: str, width: int = 1100, height: int = 900):
        self.profile = tempfile.mkdtemp(prefix="seatrial-chromium-")
        self.width, self.height = width, height
        to_chrome_r, self._to_chrome_w = os.pipe()
        self._from_chrome_r, from_chrome_w = os.pipe()

        def child_fds():  # chromium reads commands on fd 3 and writes replies on fd 4
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        args = [binary, "--headless=new", "--remote-debugging-pipe", f"--user-data-dir={self.profile}",
                "--no-first-run", "--no-default-browser-check", "--disable-gpu", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--hide-scrollbars", "--mute-audio", f"--window-size={width},{height}", "about:blank"]
        if os.geteuid() == 0:
            args.insert(1, "--no-sandbox")
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, close_fds=False, preexec_fn=child_fds)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._next_id = 0
        self.events: list[dict] = []
        self.session = None
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                  mobile=False)

    def _read_message(self, timeout: float) -> dict:
        import select

        deadline = time.monotonic() + timeout
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_chrome_r], [], [], left)[0]:
                raise TimeoutError("no reply from chromium")
            chunk = os.read(self._from_chrome_r, 1 << 20)
            if not chunk:
                err = self.proc.stderr.read().decode(errors="replace")[-2000:] if self.proc.poll() is not None else ""
                raise RuntimeError(f"chromium closed the pipe: {err}")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, timeout: float = 30.0, **params) -> dict:
        self._next_id += 1
        mid = self._next_id
        msg = {"id": mid, "method": method, "params": params}
        if self.session and not method.startswith("Target."):
            msg["sessionId"] = self.session
        os.write(self._to_chrome_w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read_message(timeout)
            if reply.get("id") == mid:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def wait_event(self, method: str, timeout: float = 30.0) -> dict:
        for ev in self.events:
            if ev["method"] == method:
                return ev
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            reply = self._read_message(deadline - time.monotonic())
            if "method" in reply:
                self.events.append(reply)
                if reply["method"] == method:
                    return reply
        raise TimeoutError(method)

    def load(self, path: Path) -> None:
        self.events.clear()
        self.call("Page.navigate", url=Path(path).resolve().as_uri())
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression: str):
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def screenshot(self, clip: dict | None = None) -> np.ndarray:
        """PNG of the page (or of ``clip`` in CSS px, page coordinates) as an RGB(A) float array."""
        import matplotlib.image as mpimg

        if clip is None:   # the whole page
            size = self.call("Page.getLayoutMetrics")["cssContentSize"]
            clip = {"x": 0, "y": 0, "width": size["width"], "height": size["height"]}
        params = {"format": "png", "captureBeyondViewport": True, "clip": {**clip, "scale": 1}}
        data = base64.b64decode(self.call("Page.captureScreenshot", **params)["data"])
        return mpimg.imread(io.BytesIO(data), format="png")

    def problems(self) -> list[str]:
        """Console errors, uncaught exceptions, error log entries and non-local requests seen
        since the last load."""
        out = []
        for ev in self.events:
            m, p = ev["method"], ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console." + p["type"] + ": " + " ".join(str(a.get("value", a.get("description")))
                                                                   for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                out.append("exception: " + json.dumps(p.get("exceptionDetails", {}))[:300])
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}")
            elif m == "Network.requestWillBeSent":
                scheme = urlparse(p["request"]["url"]).scheme
                if scheme not in ("file", "data", "about"):
                    out.append(f"network request: {p['request']['url']}")
            elif m == "Network.loadingFailed":
                out.append(f"loading failed: {p.get('errorText')}")
        return out

    def close(self) -> None:
        try:
            self.proc.kill()
            self.proc.wait(timeout=10)
        finally:
            for fd in (self._to_chrome_w, self._from_chrome_r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self.proc.stderr.close()
            shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def browser():
    binary = find_chromium()
    if binary is None:
        pytest.skip("no chromium/chromium-browser on PATH: run tests/install_browser.sh (Debian package 'chromium')")
    b = Browser(binary)
    try:
        yield b
    finally:
        b.close()


# --------------------------------------------------------------------------- what the page holds


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k == "id" and v:
                self.ids.add(v)
            if k in ("href", "src", "xlink:href") and v:
                self.refs.append(v)


def broken_links(html_path: Path) -> list[str]:
    """Every href/src of the page that is neither an existing file (relative to the page)
    nor an #anchor that names an id of the page; absolute URLs count as broken (no network)."""
    p = _Links()
    p.feed(html_path.read_text(encoding="utf-8"))
    bad = []
    for ref in p.refs:
        u = urlparse(ref)
        if u.scheme == "data":
            continue
        if u.scheme or u.netloc:
            bad.append(f"{ref}: not a relative link")
        elif not u.path:
            if u.fragment not in p.ids:
                bad.append(f"{ref}: no element with this id")
        elif not (html_path.parent / unquote(u.path)).exists():
            bad.append(f"{ref}: {html_path.parent / unquote(u.path)} does not exist")
    return bad


FIGURE_BOXES = """JSON.stringify([...document.querySelectorAll('figure')].map(f => {
  const s = f.querySelector('svg'); const r = (s || f).getBoundingClientRect();
  return {id: f.id, svg: !!s, x: r.left + window.scrollX, y: r.top + window.scrollY,
          width: r.width, height: r.height};
}))"""


def blank_figures(b: Browser) -> list[str]:
    """Figures without an SVG, with an empty box, or whose screenshot is (nearly) one colour."""
    bad = []
    for box in json.loads(b.evaluate(FIGURE_BOXES)):
        if not box["svg"] or box["width"] < 50 or box["height"] < 30:
            bad.append(f"{box['id']}: no SVG or an empty box ({box['width']:.0f}x{box['height']:.0f})")
            continue
        img = b.screenshot({k: box[k] for k in ("x", "y", "width", "height")})[..., :3]
        grey = img.mean(axis=2)
        ink = float((grey < 0.9).mean())     # share of pixels clearly darker than the white page
        if grey.std() < 0.03 or ink < 0.01:
            bad.append(f"{box['id']}: blank (std {grey.std():.3f}, ink {ink:.3%})")
    return bad


# --------------------------------------------------------------------------- the tests


@pytest.fixture(scope="module")
def report(sample_run, tmp_path_factory):
    """The report of the session's sample_trials run, written into a copy of its output folder
    (the session fixture must not be modified)."""
    src, _ = sample_run
    out = tmp_path_factory.mktemp("report_out") / "out"
    shutil.copytree(src, out, ignore=shutil.ignore_patterns("normalized", ".seatrial.lock"))
    return out, fleet_report.write_report(out)


def test_harness_sees_a_broken_page(browser, tmp_path):
    """The checks fail on a page made to fail: a console error, a missing image, a blank figure,
    a broken link (so the green result on the report is not a blind harness)."""
    (tmp_path / "ok.txt").write_text("x")
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><a href="ok.txt">ok</a><a href="missing.rrd">t</a>'
                    '<a href="#nowhere">n</a><img src="nothere.png">'
                    '<figure id="fig-blank" style="width:400px"><svg width="400" height="200"></svg></figure>'
                    "<script>console.error('boom')</script></body></html>")
    browser.load(page)
    problems = browser.problems()
    assert any("boom" in p for p in problems), problems
    assert any("nothere.png" in p or "loading failed" in p for p in problems), problems
    blank = blank_figures(browser)
    assert len(blank) == 1 and blank[0].startswith("fig-blank: blank"), blank
    bad = broken_links(page)
    assert len(bad) == 3 and {b.split(":")[0] for b in bad} == {"missing.rrd", "#nowhere", "nothere.png"}, bad


def test_report_loads_clean_in_chromium(browser, report):
    out, path = report
    assert path == out / "report" / "index.html"
    browser.load(path)
    assert browser.problems() == []
    ids = json.loads(browser.evaluate(
        "JSON.stringify([...document.querySelectorAll('section[id]')].map(s => s.id))"))
    assert [s for s in SECTION_IDS if s not in ids] == []
    # every section is laid out and visible (not an empty box)
    heights = json.loads(browser.evaluate(
        "JSON.stringify(Object.fromEntries([...document.querySelectorAll('section[id]')]"
        ".map(s => [s.id, s.getBoundingClientRect().height])))"))
    assert all(h > 40 for h in heights.values()), heights
    figs = json.loads(browser.evaluate(FIGURE_BOXES))
    fig_ids = {f["id"] for f in figs}
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        zz_vessels = [r[0] for r in con.execute(
            "SELECT DISTINCT vessel_id FROM kt_estimates WHERE method = 'output_error' AND status = 'ok' "
            "AND trial_id IN (SELECT trial_id FROM trials WHERE kind = 'zigzag') ORDER BY 1").fetchall()]
        gap_vessels = [r[0] for r in con.execute(
            "SELECT DISTINCT vessel_id FROM model_gaps WHERE trial_id = '' ORDER BY 1").fetchall()]
    finally:
        con.close()
    expected = ({"fig-kt-hull-form", "fig-imo-margins", "fig-j-ranking"}
                | {f"fig-kt-dates-{v}" for v in zz_vessels} | {f"fig-gaps-{v}" for v in gap_vessels})
    assert expected <= fig_ids, expected - fig_ids
    assert blank_figures(browser) == []
    assert broken_links(path) == []


def test_report_content_matches_the_database(browser, report):
    """What the page shows is what the tables hold: every rejected file with its reason, the
    vessels failing IMO (sample_trials/README.md: three 20/20 trials fail the 25° limit), one
    trace link and show command per traced trial, the J ranking in the order of J with the
    ship's autopilot (the view j_ranking's), both IMO tables sorted by margin."""
    out, path = report
    browser.load(path)
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        rejected = con.execute("SELECT path, reason FROM files WHERE status = 'rejected' ORDER BY path").fetchall()
        failing = [r[0] for r in con.execute(
            "SELECT DISTINCT vessel_id FROM zigzag_characteristics WHERE NOT imo_pass ORDER BY 1").fetchall()]
        traced = con.execute("SELECT vessel_id, trial_id, trace_path FROM trials WHERE trace_path IS NOT NULL "
                             "ORDER BY vessel_id, trial_id").fetchall()
        j_order = [r[0] for r in con.execute(   # the ranking's order: J with the ship's own autopilot
            "SELECT vessel_id FROM criterion WHERE scope = 'vessel_given_autopilot' AND status = 'ok' "
            "AND speed_constraint = 'constant_speed' ORDER BY J, vessel_id").fetchall()]
    finally:
        con.close()

    def cells(table_id: str) -> list[list[str]]:
        return json.loads(browser.evaluate(
            f"JSON.stringify([...document.querySelectorAll('#{table_id} tbody tr')]"
            ".map(tr => [...tr.cells].map(td => td.innerText)))"))

    assert len(rejected) == 7   # sample_trials/README.md: 7 files are bad on purpose
    assert [(r[0], r[2]) for r in cells("rejected-table")] == rejected
    verdicts = {r[0]: r for r in cells("imo-verdicts")}
    assert failing and sorted(v for v, r in verdicts.items() if r[1] == "FAIL") == failing
    assert sum(int(r[3]) for r in verdicts.values()) == 3   # sample_trials/README.md: three 20/20 fail
    for r in cells("imo-trials"):   # margin = limit - overshoot, as printed (one decimal)
        if r[4] and r[5]:
            assert abs(float(r[5]) - float(r[4]) - float(r[6])) <= 0.11, r
    rows = cells("traces-table")
    assert [(r[0], r[1], r[3]) for r in rows] == traced
    assert [r[4] for r in rows] == [f"seatrial show {v} {t} --out {out}" for v, t, _ in traced]
    hrefs = json.loads(browser.evaluate(
        "JSON.stringify([...document.querySelectorAll('#traces-table a')].map(a => a.getAttribute('href')))"))
    assert hrefs == [f"../{p}" for _, _, p in traced]
    assert [r[1] for r in cells("j-constant_speed")] == j_order
    heads = json.loads(browser.evaluate("JSON.stringify([...document.querySelectorAll('#j-constant_speed th')]"
                                        ".map(th => th.innerText))"))
    assert any(h.startswith("J_given_autopilot") for h in heads) and any(h.startswith("J_optimal_autopilot")
                                                                         for h in heads), heads
    assert "kp_change [deg/deg]" in heads and "rank_optimal" in heads
    margins = [float(r[5]) for r in cells("imo-verdicts") if r[5]]
    assert margins == sorted(margins) and margins[0] < 0, margins          # worst first
    trial_margins = [min(float(x) for x in (r[6], r[9]) if x) for r in cells("imo-trials") if r[6] or r[9]]
    assert trial_margins == sorted(trial_margins), trial_margins
    # the loading condition is not stored today: the page says so instead of guessing
    if fleet_data.LOADING_COLUMNS[0] not in _trial_columns(out):
        assert browser.evaluate("document.getElementById('loading-note') !== null")


def _cells(browser: Browser, table_id: str) -> list[list[str]]:
    return json.loads(browser.evaluate(
        f"JSON.stringify([...document.querySelectorAll('#{table_id} tbody tr')]"
        ".map(tr => [...tr.cells].map(td => td.innerText)))"))


def _trial_columns(out: Path) -> list[str]:
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        return [r[0] for r in con.execute(
            "SELECT column_name FROM information_schema.columns WHERE table_name = 'trials'").fetchall()]
    finally:
        con.close()


def test_report_screenshot(browser, report):
    """A full-page screenshot of the report is mostly not blank. With SEATRIAL_REPORT_PNG=PATH
    it also writes the excerpt committed as docs/report.png (overview to the IMO margins)."""
    _, path = report
    browser.load(path)
    img = browser.screenshot(None)
    assert img.shape[0] > 2000 and img.shape[1] == browser.width
    assert img[..., :3].mean(axis=2).std() > 0.05
    target = os.environ.get("SEATRIAL_REPORT_PNG")
    if target:
        write_docs_screenshot(browser, Path(target))


def write_docs_screenshot(b: Browser, target: Path, scale: float = 0.8) -> None:
    """The top of the loaded report down to the IMO margins figure, at ``scale``, as a
    256-colour PNG (about 100 kB)."""
    from PIL import Image

    bottom = b.evaluate("(() => { const r = document.getElementById('fig-imo-margins').getBoundingClientRect();"
                        " return r.bottom + window.scrollY + 10; })()")
    clip = {"x": 0, "y": 0, "width": b.width, "height": bottom, "scale": scale}
    png = base64.b64decode(b.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                                  clip=clip)["data"])
    im = Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=256, method=Image.Quantize.MAXCOVERAGE)
    im.save(target, optimize=True)


def test_loading_condition_dates_and_runs_table_when_present(browser, report, tmp_path):
    """Forward compatibility with the schema other modules are changing: when the trials table
    has a ``loading`` column, the runs table exists and trials have several dates, the report
    uses them (no 'unknown' note, the newest run, one point per date) and still renders."""
    src, _ = report
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(src / "fleet.duckdb", out / "fleet.duckdb")
    con = duckdb.connect(str(out / "fleet.duckdb"))
    try:
        con.execute("ALTER TABLE trials ADD COLUMN IF NOT EXISTS loading VARCHAR")
        con.execute("UPDATE trials SET loading = CASE WHEN trial_id LIKE '%-port' THEN 'ballast' ELSE 'laden' END")
        con.execute("UPDATE trials SET trial_date = '2026-06-01' WHERE trial_id LIKE '%-stbd'")
        # a trial no IMO criterion applies to, made inconsistent on purpose: the check must show it
        con.execute("UPDATE zigzag_characteristics SET imo_pass = NULL WHERE trial_id = 'tanker-c-zz20-port'")
        con.execute("DROP TABLE IF EXISTS runs")  # the pipeline's own runs table, replaced by a small one
        con.execute("CREATE TABLE runs (run_id INTEGER, finished_at TIMESTAMP, ingested INTEGER, rejected INTEGER)")
        con.execute("INSERT INTO runs VALUES (1, '2026-06-01 01:00', 20, 7), (2, '2026-06-02 01:00', 3, 0)")
    finally:
        con.close()
    data = fleet_data.load_report_data(out)
    assert data.loading_column == "loading"
    assert set(data.kt["loading"]) == {"ballast", "laden"}
    assert data.last_run_source == "runs table" and data.last_run["run_id"] == 2
    cargo = data.kt[data.kt["vessel_id"] == "cargo-a"]
    assert sorted(set(cargo["trial_date"])) == ["2026-03-02", "2026-06-01"]
    path = fleet_report.write_report(out)
    browser.load(path)
    assert browser.problems() == []
    assert browser.evaluate("document.getElementById('loading-note') === null")
    assert blank_figures(browser) == []
    tanker_c = [r for r in _cells(browser, "imo-verdicts") if r[0] == "tanker-c"][0]
    assert tanker_c[1:5] == ["pass", "3", "0", "1"], tanker_c
    assert [r[10] for r in _cells(browser, "imo-trials") if r[1] == "tanker-c-zz20-port"] == ["n/a"]
    failed = [r[0] for r in _cells(browser, "checks-table") if r[2] != "ok"]
    assert failed == ["imo_pass_consistent"], failed
    assert browser.evaluate("document.querySelector('#checks details').open")
    last = json.loads(browser.evaluate(
        "JSON.stringify(Object.fromEntries([...document.querySelectorAll('#last-run th')]"
        ".map((th, i) => [th.innerText, document.querySelectorAll('#last-run td')[i].innerText])))"))
    assert last["run id"] == "2" and last["ingested"] == "3", last


def test_report_command(report, tmp_path):
    """The Typer command the CLI registers: writes the page; a folder without a database is a
    clear error (exit 1) that names the file."""
    import typer
    from typer.testing import CliRunner

    app = typer.Typer()
    app.command("report")(fleet_report.report_command)

    @app.callback()
    def _main():  # keep `report` a subcommand
        pass

    src, _ = report
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(src / "fleet.duckdb", out / "fleet.duckdb")
    res = CliRunner().invoke(app, ["report", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "report" / "index.html").is_file() and "index.html" in res.output
    empty = tmp_path / "empty"
    empty.mkdir()
    res = CliRunner().invoke(app, ["report", "--out", str(empty)])
    assert res.exit_code == 1
    assert str(empty / "fleet.duckdb") in res.output and "seatrial run" in res.output


def test_empty_fleet_report_loads(browser, tmp_path):
    """A database with the schema and no rows (every file rejected, or a first run on an empty
    archive): every section is there and says there is nothing, the placeholders render."""
    from seatrial.store import db

    con = db.open_database(tmp_path / "fleet.duckdb")
    con.close()
    path = fleet_report.write_report(tmp_path)
    browser.load(path)
    assert browser.problems() == []
    ids = json.loads(browser.evaluate("JSON.stringify([...document.querySelectorAll('section[id]')].map(s => s.id))"))
    assert ids == SECTION_IDS
    assert blank_figures(browser) == []
    assert broken_links(path) == []
    assert "No file was rejected" in browser.evaluate("document.getElementById('rejected').innerText")
    assert "No trial has a trace" in browser.evaluate("document.getElementById('traces').innerText")


SCREEN = """JSON.stringify({sw: document.documentElement.scrollWidth, vw: window.innerWidth,
  out: [...document.querySelectorAll('body *')].filter(e => e.getBoundingClientRect().right > window.innerWidth + 1
        && !e.closest('table, figure')).map(e => e.tagName + '#' + e.id).slice(0, 10),
  px_per_pt: [...document.querySelectorAll('figure svg')].map(s => [s.closest('figure').id,
        s.getBoundingClientRect().width / s.viewBox.baseVal.width]),
  boxes: [...document.querySelectorAll('table, figure')].map(e => [e.id || e.tagName,
        e.getBoundingClientRect().right <= window.innerWidth + 1,
        getComputedStyle(e).overflowX]),
  font: Math.min(...[...document.querySelectorAll('p, td, li, figcaption')].filter(e => e.innerText.trim())
        .map(e => parseFloat(getComputedStyle(e).fontSize)))})"""


@pytest.mark.parametrize("width", [400, 1400])
def test_report_reads_on_a_phone_and_a_wide_screen(report, width):
    """Issue #24 item 5: at 400 px (a phone) and 1400 px the page is exactly as wide as the
    screen (its scrollWidth): a wide table or figure scrolls inside its own box; every figure is
    drawn at 1 px per pt or more (fleet_figures.FONT_PT: its smallest text is 9 px or more); the
    page's text is 11 px or more. Before: 524 px at 400 (the per-vessel grid's 500 px columns)."""
    from seatrial.report.fleet_figures import FONT_PT

    binary = find_chromium()
    if binary is None:
        pytest.skip("no chromium/chromium-browser on PATH: run tests/install_browser.sh (Debian package 'chromium')")
    _, path = report
    b = Browser(binary, width=width, height=900)
    try:
        b.load(path)
        assert b.problems() == []
        m = json.loads(b.evaluate(SCREEN))
    finally:
        b.close()
    assert m["vw"] == width and m["sw"] == width, m
    assert m["out"] == [], m["out"]
    assert m["px_per_pt"] and all(r >= 1.0 - 1e-6 for _, r in m["px_per_pt"]), m["px_per_pt"]
    assert FONT_PT >= 9
    assert all(inside and overflow in ("auto", "scroll") for _, inside, overflow in m["boxes"]), m["boxes"]
    assert m["font"] >= 11, m["font"]


def test_gap_findings_show_the_values_the_failures_and_what_to_do(browser, report):
    """Issue #24 item 4: beside each effect its fitted value (sample_trials/README.md: cargo-a
    delta_r = +0.3 deg), the vessel's failing 20/20 to port with the effect's share of its first
    overshoot, and the action (the rudder indicator's zero; repeat the failing zigzag)."""
    _, path = report
    browser.load(path)
    text = browser.evaluate("document.getElementById('findings-cargo-a').innerText")
    assert re.search(r"delta_r_deg = \+0\.(29|30)\d* deg", text), text
    assert "cargo-a-zz20-port (20/20 to port): first overshoot" in text, text
    share = re.search(r"the effect's share ([+-][0-9.]+)°, without it ([0-9.]+)°", text)
    assert share and 0.2 < float(share.group(1)) < 0.8, text     # delta_r > 0 turns more to port
    assert "rudder indicator's zero" in text and "repeat the failing 20/20 to port" in text
    assert browser.evaluate("document.getElementById('findings-tanker-c') === null")  # README: delta_r 0
