"""NMEA ingest throughput against pynmea2 (issue #2 item 8; not a timed test).

`python -m bench ingest` (or `python bench/bench_ingest.py`): builds a 15-minute
10 Hz synthetic NMEA trial (a TAG block ``\\c:<unix ms>*hh\\`` on every line,
HDT+ROT+RSA per sample, RMC+VTG at 1 Hz, real checksums), then times in the
same process, best of several repeats:

* ``parse_nmea`` (the compiled common path, seatrial.ingest._nmea_fast; sentence
  and TAG checksums verified, every field decoded, times assigned) on the file's bytes;
* ``parse_nmea(compiled=False)`` (the NumPy common path, the fallback without numba);
* ``ingest_file`` (the whole stage: read, parse, normalise, checks), and the same with
  the NumPy parser;
* pynmea2 parsing the same lines with ``check=True`` (the TAG block is split off
  first with ``str.rpartition``, pynmea2 1.19 cannot parse TAG blocks and does
  not verify their checksum; that split is included in its time).

The three alternate in rounds (each round: parse_nmea and ingest_file a few
times, pynmea2 once) and each keeps its best time, on two clocks: wall
(``perf_counter``) and CPU (``process_time``, this process only: on a shared,
oversubscribed machine the wall clock also counts the time the process waited
for a core). Prints lines/s of each and the ratios. Target (issue #14):
ingest_file >= 10x pynmea2.

The kernel's compile time: ``import seatrial.ingest.nmea`` in a fresh process with an
empty NUMBA_CACHE_DIR (numba compiles) and again with that cache filled (numba loads the
machine code), each minus the same import with SEATRIAL_NMEA_NUMPY=1 (no kernel). The
workers pay it once, at import (docs: ARCHITECTURE.md, the parser).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from seatrial.ingest import ingest_file, nmea
from seatrial.ingest.nmea import nmea_checksum, parse_nmea
from seatrial.vessel import TrialMeta, Vessel

EPOCH_MS = 1772445600000  # 2026-03-02T10:00:00Z


def synthetic_lines(minutes: float = 15.0, rate_hz: float = 10.0, seed: int = 0) -> list[str]:
    """A zigzag-like trial as TAG-block NMEA lines (see the module docstring)."""
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * rate_hz)
    t = np.arange(n) / rate_hz
    rudder = np.round(np.clip(20 * np.sin(2 * np.pi * t / 120.0), -10, 10), 1)
    rate = np.round(0.4 * np.sin(2 * np.pi * (t - 15) / 120.0) + rng.normal(0, 0.01, n), 3)
    heading = np.mod(np.round(30 + np.cumsum(rate) / rate_hz, 1), 360.0)
    out = []

    def tagged(ms: int, body: str) -> str:
        text = f"c:{ms}"
        return f"\\{text}*{nmea_checksum(text)}\\${body}*{nmea_checksum(body)}"

    for i in range(n):
        ms = EPOCH_MS + int(round(t[i] * 1000))
        if i % int(rate_hz) == 0:
            s = int(t[i])
            hms = f"10{s // 60:02d}{s % 60:02d}.00"
            out.append(tagged(ms, f"GPRMC,{hms},A,5400.{i % 10000:04d},N,01000.{i % 10000:04d},E,"
                                  f"14.9,{heading[i]:.1f},020326,,,A"))
            out.append(tagged(ms, f"GPVTG,{heading[i]:.1f},T,,M,14.9,N,27.6,K,A"))
        out.append(tagged(ms, f"HEHDT,{heading[i]:.1f},T"))
        out.append(tagged(ms, f"HEROT,{rate[i] * 60:.1f},A"))
        out.append(tagged(ms, f"AGRSA,{rudder[i]:.1f},A,,V"))
    return out


def _alternating(fns: dict, rounds: int, inner: dict) -> dict:
    """Best (wall, cpu) seconds of each function, the functions alternating in ``rounds``
    rounds, ``inner[name]`` calls per round."""
    best = {k: [float("inf"), float("inf")] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            for _ in range(inner[k]):
                w, c = time.perf_counter(), time.process_time()
                fn()
                w, c = time.perf_counter() - w, time.process_time() - c
                best[k] = [min(best[k][0], w), min(best[k][1], c)]
    return best


def import_seconds(env: dict) -> float:
    """Wall seconds of ``import seatrial.ingest.nmea`` in a fresh process with ``env`` added."""
    code = "import time; t = time.perf_counter(); import seatrial.ingest.nmea; print(time.perf_counter() - t)"
    done = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True,
                          text=True, check=True)
    return float(done.stdout.split()[-1])


def compile_seconds() -> tuple[float, float]:
    """(cold compile, cached load) seconds of the kernel at import (see the module docstring)."""
    with tempfile.TemporaryDirectory() as cache:
        base = min(import_seconds({"SEATRIAL_NMEA_NUMPY": "1"}) for _ in range(2))
        cold = import_seconds({"NUMBA_CACHE_DIR": cache}) - base
        warm = min(import_seconds({"NUMBA_CACHE_DIR": cache}) for _ in range(2)) - base
    return cold, warm


def main(quick: bool = False) -> list[dict]:
    """Print the throughputs and ratios and return them as bench.results figures
    (quick: fewer rounds on the same file)."""
    import pynmea2

    from bench.results import figure, ratio

    rounds = 3 if quick else 10

    lines = synthetic_lines()
    data = ("\r\n".join(lines) + "\r\n").encode("ascii")
    n = len(lines)

    assert nmea.COMPILED, f"the compiled parser did not load: {nmea.COMPILED_ERROR}"
    res = parse_nmea(data)
    assert res.lines_total == n and res.lines_bad == 0, (res.lines_total, res.lines_bad)
    assert res.lines_general == 0  # every line by the common path
    cold, warm = compile_seconds()

    vessel = Vessel(id="bench", name="bench", hull_form="cargo", lpp_m=150.0, beam_m=21.4,
                    draught_m=8.6, block_coefficient=0.7, speed_kn=14.9, rudder_area_m2=26.0)
    text_lines = data.decode("ascii").splitlines()

    def with_pynmea2():
        for ln in text_lines:
            pynmea2.parse(ln.rpartition("\\")[2], check=True)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.nmea"
        path.write_bytes(data)
        ingest_file(path, vessel, TrialMeta())

        def ingest_numpy():
            nmea.COMPILED = False  # parse_nmea's default: the NumPy common path
            try:
                return ingest_file(path, vessel, TrialMeta())
            finally:
                nmea.COMPILED = True

        best = _alternating({"parse_nmea": lambda: parse_nmea(data),
                             "parse_nmea_numpy": lambda: parse_nmea(data, compiled=False),
                             "ingest_file": lambda: ingest_file(path, vessel, TrialMeta()),
                             "ingest_file_numpy": ingest_numpy,
                             "pynmea2": with_pynmea2}, rounds,
                            {"parse_nmea": 5, "parse_nmea_numpy": 2, "ingest_file": 5, "ingest_file_numpy": 2,
                             "pynmea2": 1})
    print(f"synthetic trial: {n} lines ({len(data) / 1e6:.2f} MB), 15 min at 10 Hz, TAG blocks; "
          f"{rounds} alternating rounds, best of each")
    figures = []
    meta = {"best_of_rounds": rounds, "lines": n}
    for ci, clock in enumerate(("wall", "cpu")):
        rates = {k: n / v[ci] for k, v in best.items()}
        print(f"[{clock}] parse_nmea (compiled, checksums)   : {rates['parse_nmea']:12,.0f} lines/s  "
              f"({best['parse_nmea'][ci] * 1e3:.1f} ms)")
        print(f"[{clock}] parse_nmea (NumPy path)            : {rates['parse_nmea_numpy']:12,.0f} lines/s  "
              f"({best['parse_nmea_numpy'][ci] * 1e3:.1f} ms)")
        print(f"[{clock}] ingest_file (whole stage)          : {rates['ingest_file']:12,.0f} lines/s  "
              f"({best['ingest_file'][ci] * 1e3:.1f} ms)")
        print(f"[{clock}] ingest_file (NumPy parser)         : {rates['ingest_file_numpy']:12,.0f} lines/s  "
              f"({best['ingest_file_numpy'][ci] * 1e3:.1f} ms)")
        print(f"[{clock}] pynmea2.parse(check=True)          : {rates['pynmea2']:12,.0f} lines/s  "
              f"({best['pynmea2'][ci] * 1e3:.1f} ms)")
        print(f"[{clock}] ratio parse_nmea / pynmea2         : {rates['parse_nmea'] / rates['pynmea2']:12.1f} x")
        print(f"[{clock}] ratio ingest_file / pynmea2        : {rates['ingest_file'] / rates['pynmea2']:12.1f} x")
        print(f"[{clock}] ratio ingest_file NumPy / pynmea2  : "
              f"{rates['ingest_file_numpy'] / rates['pynmea2']:12.1f} x")
        print(f"[{clock}] ratio parse compiled / NumPy       : "
              f"{rates['parse_nmea'] / rates['parse_nmea_numpy']:12.1f} x")
        sfx = "" if clock == "wall" else "_cpu"
        figures += [figure(f"ingest.parse_nmea{sfx}", rates["parse_nmea"], "lines/s", clock=clock, **meta),
                    figure(f"ingest.ingest_file{sfx}", rates["ingest_file"], "lines/s", clock=clock, **meta),
                    figure(f"ingest.pynmea2{sfx}", rates["pynmea2"], "lines/s", clock=clock, **meta),
                    figure(f"ingest.parse_nmea_numpy{sfx}", rates["parse_nmea_numpy"], "lines/s", clock=clock, **meta),
                    figure(f"ingest.ingest_file_numpy{sfx}", rates["ingest_file_numpy"], "lines/s", clock=clock,
                           **meta),
                    ratio(f"ingest.parse_nmea_over_pynmea2{sfx}", rates["parse_nmea"], rates["pynmea2"],
                          f"ingest.pynmea2{sfx}", "lines/s"),
                    ratio(f"ingest.ingest_file_over_pynmea2{sfx}", rates["ingest_file"], rates["pynmea2"],
                          f"ingest.pynmea2{sfx}", "lines/s"),
                    ratio(f"ingest.ingest_file_numpy_over_pynmea2{sfx}", rates["ingest_file_numpy"],
                          rates["pynmea2"], f"ingest.pynmea2{sfx}", "lines/s"),
                    ratio(f"ingest.parse_compiled_over_numpy{sfx}", rates["parse_nmea"], rates["parse_nmea_numpy"],
                          f"ingest.parse_nmea_numpy{sfx}", "lines/s")]
    print(f"kernel compile at import: {cold:.2f} s cold (empty numba cache), {warm:.2f} s from the cache")
    figures += [figure("ingest.kernel_compile_cold_s", cold, "s"), figure("ingest.kernel_load_cached_s", warm, "s")]
    return figures


if __name__ == "__main__":
    main()
