"""Deterministic generator of the committed sample archive ``sample_trials/``.

    python -m seatrial.sim.sample_archive sample_trials      (``make sample``)

Four vessels (issue #2 item 4): three after Hasegawa (1980) Table 1 models
A (cargo ship, scaled to 150 m), B (tanker, 276 m), C (tanker, 350 m) with
Table 1's derivatives and model resistance in their vessel.toml, and a
container ship. Each has 10/10 and 20/20 zigzags to both sides and one
course-keeping (autopilot) record, spread over the five raw formats, each
with a sidecar. Plus bad files the ingest must reject. With ``--dated`` (``generate(dated=True)``)
a fifth vessel with trials on seven dates over two years (issue #24 item 6, issue #23): course
keeping with set-course changes and a few zigzags of a fouling hull, so the trend views have
something to show (:func:`dated_vessel`; its random draws are its own, the four vessels' files do
not change). Not in the committed sample yet: the tests of the sample's tables count its four
vessels (the lead's merge decides; docs/course_keeping.md).
The true simulation parameters go to ``sample_trials/README.md``. Everything is derived from
``SEED``; running it twice gives byte-identical files.
"""

from __future__ import annotations

import io
import math
import shutil
import sys
import zipfile
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import TypedDict

import numpy as np

from seatrial.common.atomic import write_bytes_atomic
from seatrial.physics.hasegawa import TABLE1, default_pd_gains
from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto
from seatrial.sim.rawwriters import (
    WRITERS,
    write_canonical_csv,
    write_nmea_tag,
    write_sidecar,
    write_vessel_toml,
)
from seatrial.sim.simulate import G_FLEET, simulate_course_keeping_record, simulate_zigzag_record

SEED = 20260302


@dataclass(frozen=True)
class SampleVessel:
    id: str
    name: str
    hull_form: str
    particulars: dict      # vessel.toml content
    k_prime: float         # true K' [-]
    t_prime: float         # true T' [-]
    delta_r_deg: float     # true neutral rudder angle [deg]
    rate_hz: float         # logging rate of the zigzags
    talkers: dict
    date: str              # trial day (UTC)

    @property
    def speed_mps(self) -> float:
        return self.particulars["speed_kn"] * KNOT

    @property
    def K(self) -> float:
        return self.k_prime * self.speed_mps / self.particulars["lpp_m"]

    @property
    def T(self) -> float:
        return self.t_prime * self.particulars["lpp_m"] / self.speed_mps


def _from_table1(model: str, lpp_m: float, rudder_area_ratio: float, **extra) -> dict:
    m = TABLE1[model]
    s = lpp_m / m["lpp"]
    speed_kn = round(m["fn"] * math.sqrt(G_FLEET * lpp_m) / KNOT, 2)
    d: dict[str, object] = {
        "lpp_m": lpp_m, "beam_m": round(m["beam"] * s, 2), "draught_m": round(m["draught"] * s, 2),
        "block_coefficient": m["cb"], "speed_kn": speed_kn,
        "rudder_area_m2": round(lpp_m * m["draught"] * s * rudder_area_ratio, 1),
        "rudder_aspect_ratio": m["ar"],
        "wake_fraction": None if m["one_minus_w"] is None else round(1.0 - m["one_minus_w"], 3),
    }
    d.update(extra)
    d["resistance"] = {"model_r_uu": m["r_uu"] * 1e-3, "model_lpp_m": m["lpp"]}
    d["derivatives"] = {k: (None if (x := m[k]) is None else round(x * 1e-3, 8))
                        for k in ("m_y", "x_vr", "x_vv", "x_rr")}
    return d


def sample_vessels() -> list[SampleVessel]:
    return [
        SampleVessel("cargo-a", "Cargo ship after Hasegawa's model A", "cargo",
                     _from_table1("A", 150.0, 1 / 49.5, propeller_diameter_m=5.5, thrust_deduction=0.20),
                     k_prime=2.0, t_prime=2.2, delta_r_deg=0.3, rate_hz=2.0,
                     talkers={"HDT": "HE", "ROT": "HE", "RSA": "AG", "RMC": "GP", "VTG": "GP", "ZDA": "GP"},
                     date="2026-03-02"),
        SampleVessel("tanker-b", "Tanker after Hasegawa's model B", "tanker",
                     _from_table1("B", 276.0, 1 / 55.0, propeller_diameter_m=8.4),
                     k_prime=1.8, t_prime=3.0, delta_r_deg=-0.4, rate_hz=1.0,
                     talkers={"HDT": "II", "ROT": "II", "RSA": "II", "RMC": "II", "VTG": "II", "ZDA": "II"},
                     date="2026-03-09"),
        SampleVessel("tanker-c", "Tanker after Hasegawa's model C", "tanker",
                     _from_table1("C", 350.0, 1 / 60.0, propeller_diameter_m=9.8),
                     k_prime=1.6, t_prime=3.8, delta_r_deg=0.0, rate_hz=1.0,
                     talkers={"HDT": "HE", "ROT": "TI", "RSA": "AG", "RMC": "GN", "VTG": "GN", "ZDA": "GN"},
                     date="2026-03-16"),
        SampleVessel("container-d", "Container ship, 250 m", "container",
                     {"lpp_m": 250.0, "beam_m": 32.2, "draught_m": 11.0, "block_coefficient": 0.60,
                      "speed_kn": 21.0, "rudder_area_m2": 61.0, "rudder_aspect_ratio": 1.8,
                      "propeller_diameter_m": 8.0, "wake_fraction": 0.25, "thrust_deduction": 0.18},
                     k_prime=2.6, t_prime=1.6, delta_r_deg=-0.2, rate_hz=1.0,
                     talkers={"HDT": "GP", "ROT": "HE", "RSA": "II", "RMC": "GP", "VTG": "GP", "ZDA": "GP"},
                     date="2026-03-23"),
    ]


FORMATS = ("nmea_tag", "nmea_iso", "nmea_bare", "csv", "bridgelog_eu")
TRIALS = (  # (suffix, kind, rudder, trigger, first_side)
    ("zz10-stbd", "zigzag", 10.0, 10.0, 1),
    ("zz10-port", "zigzag", 10.0, 10.0, -1),
    ("zz20-stbd", "zigzag", 20.0, 20.0, 1),
    ("zz20-port", "zigzag", 20.0, 20.0, -1),
    ("ck", "course_keeping", None, None, None),
)
CK_DURATION_S = 900.0
CK_RATE_HZ = 1.0


def _vessel_toml(v: SampleVessel, kp: float, kd: float) -> dict:
    d: dict[str, object] = {"id": v.id, "name": v.name, "hull_form": v.hull_form}
    d.update({k: val for k, val in v.particulars.items() if not isinstance(val, dict)})
    d["rudder_sign"] = "starboard"
    for k, val in v.particulars.items():
        if isinstance(val, dict):
            d[k] = val
    d["autopilot"] = {"kp": round(kp, 3), "kd": round(kd, 2)}
    return d


class _RecordArgs(TypedDict):
    """The keyword arguments both record simulators of :func:`generate` share."""

    rng: np.random.Generator
    speed_mps: float
    start: datetime
    start_pos: tuple[float, float]


def _write_record(folder: Path, trial_id: str, fmt: str, rec, v: SampleVessel) -> Path:
    fn, ext = WRITERS[fmt]
    path = folder / f"{trial_id}.{ext}"
    if fmt.startswith("nmea"):
        fn(path, rec, talkers=v.talkers)
    elif fmt == "bridgelog_eu":
        fn(path, rec, vessel_name=v.name)
    else:
        fn(path, rec)
    return path


def _xlsx_bytes() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, text in (("[Content_Types].xml", "<Types/>"), ("xl/workbook.xml", "<workbook/>"),
                           ("xl/worksheets/sheet1.xml", "<worksheet><sheetData/></worksheet>")):
            z.writestr(zipfile.ZipInfo(name, date_time=(2026, 3, 2, 12, 0, 0)), text)
    return buf.getvalue()


def _corrupt_checksums(path: Path, rng: np.random.Generator, fraction: float) -> int:
    lines = path.read_bytes().split(b"\r\n")
    n_bad = 0
    for i, line in enumerate(lines):
        if line and rng.random() < fraction:
            cs = int(line[-2:], 16)
            lines[i] = line[:-2] + f"{cs ^ 0x5A:02X}".encode()
            n_bad += 1
    write_bytes_atomic(path, b"\r\n".join(lines))
    return n_bad


def generate(out_dir, dated: bool = False) -> dict:
    """Write the archive into ``out_dir`` (its generated folders are replaced); return the truth."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vessels = sample_vessels()
    for name in [v.id for v in vessels] + ["unknown-e", DATED_ID]:
        if (out / name).exists():
            shutil.rmtree(out / name)
    trials, vrows, bad = [], [], []
    for vi, v in enumerate(vessels):
        folder = out / v.id
        plant = LinearNomoto(K=v.K, T=v.T, delta_r_deg=v.delta_r_deg)
        kp, kd = default_pd_gains(v.K, v.T)
        write_vessel_toml(folder / "vessel.toml", _vessel_toml(v, kp, kd),
                          header=f"{v.name}; generated by `python -m seatrial.sim.sample_archive` (seed {SEED})")
        vrows.append(dict(v=v, kp=kp, kd=kd))
        day = datetime.fromisoformat(v.date).replace(hour=9, tzinfo=timezone.utc)
        course = (35.0, 200.0, 120.0, 300.0)[vi]
        for ti, (suffix, kind, rud, trig, side) in enumerate(TRIALS):
            rng = np.random.default_rng([SEED, vi, ti])
            trial_id = f"{v.id}-{suffix}"
            fmt = FORMATS[(vi + ti) % len(FORMATS)]
            start = day + timedelta(minutes=40 * ti)
            common = _RecordArgs(rng=rng, speed_mps=v.speed_mps, start=start,
                                 start_pos=(54.0 + 0.1 * vi, 7.0 + 0.2 * ti))
            if kind == "zigzag":
                if rud is None or trig is None or side is None:
                    raise ValueError(f"TRIALS {suffix}: a zigzag needs its rudder, trigger and first side")
                # 9 rudder orders: periods 1-3 complete, so Journée's mean over
                # the 2nd and 3rd periods is available (detect flags fewer)
                rec = simulate_zigzag_record(plant, rud, trig, first_side=side, rate_hz=v.rate_hz,
                                             n_executes=9,
                                             helmsman_delay_s=(0.5, 3.0), start_heading_deg=course,
                                             **common)
            else:
                rec = simulate_course_keeping_record(plant, duration_s=CK_DURATION_S, rate_hz=CK_RATE_HZ,
                                                     course_deg=course, kp=kp, kd=kd, **common)
            path = _write_record(folder, trial_id, fmt, rec, v)
            meta = {"kind": kind, "rudder_deg": rud, "trigger_deg": trig,
                    "first_side": None if side is None else ("starboard" if side > 0 else "port"),
                    "format": "bridgelog_eu" if fmt == "bridgelog_eu" else None,
                    "date": v.date, "notes": "simulated (seatrial.sim.sample_archive)"}
            write_sidecar(folder / f"{trial_id}.toml", meta)
            trials.append(dict(vessel=v, trial_id=trial_id, file=path.relative_to(out).as_posix(),
                               format=fmt, rec=rec, size=path.stat().st_size))

    # ---- bad files (each must be rejected by ingest with the reason code given)
    rng = np.random.default_rng([SEED, 99])
    p = out / "cargo-a" / "cargo-a-empty.nmea"
    write_bytes_atomic(p, b"")
    bad.append((p, "empty_file", "zero bytes"))
    p = out / "tanker-b" / "tanker-b-garbage.nmea"
    write_bytes_atomic(p, rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    bad.append((p, "binary_garbage", "4 KiB of random bytes"))
    p = out / "cargo-a" / "cargo-a-export.xlsx"
    write_bytes_atomic(p, _xlsx_bytes())
    bad.append((p, "not_a_trial_log", "a spreadsheet (zip) export: not a trial-log type, takes no trial id"))
    v = vessels[0]
    plant = LinearNomoto(K=v.K, T=v.T, delta_r_deg=v.delta_r_deg)
    rec = simulate_zigzag_record(plant, 10.0, 10.0, rate_hz=1.0, rng=rng, speed_mps=v.speed_mps,
                                 start_heading_deg=80.0,
                                 start=datetime(2026, 3, 30, 9, 0, tzinfo=timezone.utc))
    p = out / "unknown-e" / "unknown-e-zz10.nmea"
    write_nmea_tag(p, rec)
    bad.append((p, "invalid_vessel_toml", "a good log in a vessel folder without vessel.toml"))
    v = vessels[2]
    plant = LinearNomoto(K=v.K, T=v.T, delta_r_deg=v.delta_r_deg)
    rec = simulate_zigzag_record(plant, 10.0, 10.0, rate_hz=1.0, rng=rng, speed_mps=v.speed_mps, n_executes=3,
                                 start_heading_deg=150.0,
                                 start=datetime(2026, 3, 17, 9, 0, tzinfo=timezone.utc))
    p = out / v.id / f"{v.id}-badcs.nmea"
    write_nmea_tag(p, rec, talkers=v.talkers)
    n_bad = _corrupt_checksums(p, rng, 0.8)
    bad.append((p, "too_few_valid_lines", f"{n_bad} of {rec.t.size * 3 + len(np.unique(rec.unix_ms // 1000)) * 2} "
                                          "sentence checksums corrupted (80 %)"))
    v = vessels[3]
    plant = LinearNomoto(K=v.K, T=v.T, delta_r_deg=v.delta_r_deg)
    rec = simulate_zigzag_record(plant, 10.0, 10.0, rate_hz=2.0, rng=rng, speed_mps=v.speed_mps,
                                 start_heading_deg=300.0,
                                 start=datetime(2026, 3, 24, 9, 0, tzinfo=timezone.utc))
    import dataclasses
    rec = dataclasses.replace(rec, rudder_deg=-rec.rudder_deg)
    p = out / v.id / f"{v.id}-signflip.csv"
    write_canonical_csv(p, rec)
    write_sidecar(out / v.id / f"{v.id}-signflip.toml",
                  {"kind": "zigzag", "rudder_deg": 10.0, "trigger_deg": 10.0, "date": "2026-03-24",
                   "notes": "rudder logged with the wrong sign (positive = port) while vessel.toml says starboard"})
    bad.append((p, "rudder_sign", "a 10/10 zigzag whose rudder column has the opposite sign"))

    dated_truth = dated_vessel(out) if dated else None
    text = _readme(out, vrows, trials, bad) + (_dated_readme(dated_truth) if dated_truth else "")
    write_bytes_atomic(out / "README.md", text.encode("utf-8"))
    return {"vessels": vrows, "trials": trials, "bad": bad, "dated": dated_truth}


# ---- the dated vessel (issue #24 item 6): something to trend
DATED_ID = "bulker-e"
DATED_DATES = ("2025-01-13", "2025-05-12", "2025-09-15", "2026-01-12", "2026-05-11", "2026-09-14", "2027-01-11")
DATED_FOULING_PCT_PER_YEAR = 10.0  # T' rises 10 % a year (no docking in the two years): a stated choice
DATED_ZIGZAG_DATES = (0, 3, 6)     # a 10/10 zigzag on these dates (indices of DATED_DATES)
DATED_FORMATS = ("nmea_tag", "csv", "nmea_iso")  # formats that log the set heading (HTD, CSV column)


def _dated_particulars() -> SampleVessel:
    return SampleVessel(DATED_ID, "Bulk carrier, 200 m, two years of course keeping", "bulker",
                        {"lpp_m": 200.0, "beam_m": 32.3, "draught_m": 12.0, "block_coefficient": 0.82,
                         "speed_kn": 14.0, "rudder_area_m2": 42.0, "rudder_aspect_ratio": 1.7,
                         "propeller_diameter_m": 7.0, "wake_fraction": 0.36, "thrust_deduction": 0.2},
                        k_prime=1.9, t_prime=3.0, delta_r_deg=0.1, rate_hz=1.0,
                        talkers={"HDT": "HE", "ROT": "HE", "RSA": "AG", "RMC": "GP", "VTG": "GP", "ZDA": "GP",
                                 "HTD": "AG"},
                        date=DATED_DATES[0])


def dated_vessel(out: Path) -> dict:
    """Write ``bulker-e``: on each of DATED_DATES a 30-min 1 Hz course-keeping record with three
    +-5 deg set-course changes in a moderate sea (seatrial.sim.course_keeping), on three of them a
    10/10 zigzag; the hull fouls (T' + DATED_FOULING_PCT_PER_YEAR a year, K' unchanged). Returns
    the truth (vessel, kp, kd, trials with date, K', T')."""
    from datetime import date

    from seatrial.sim.course_keeping import simulate_stretch
    from seatrial.sim.schedules import fouled_indices

    v = _dated_particulars()
    folder = out / v.id
    kp, kd = default_pd_gains(v.K, v.T)
    write_vessel_toml(folder / "vessel.toml", _vessel_toml(v, kp, kd),
                      header=f"{v.name}; generated by `python -m seatrial.sim.sample_archive` (seed {SEED})")
    first = date.fromisoformat(DATED_DATES[0])
    trials = []
    for i, day in enumerate(DATED_DATES):
        d = date.fromisoformat(day)
        kpr, tpr = fouled_indices(v.k_prime, v.t_prime, d, [], DATED_FOULING_PCT_PER_YEAR, start=first)
        U, L = v.speed_mps, v.particulars["lpp_m"]
        plant = LinearNomoto(K=kpr * U / L, T=tpr * L / U, delta_r_deg=v.delta_r_deg)
        start = datetime.fromisoformat(day).replace(hour=8, tzinfo=timezone.utc)
        kinds = [("ck", None)] + ([("zz10-stbd", 1)] if i in DATED_ZIGZAG_DATES else [])
        for ti, (suffix, side) in enumerate(kinds):
            rng = np.random.default_rng([SEED, 50, i, ti])
            trial_id = f"{v.id}-{day}-{suffix}"
            fmt = DATED_FORMATS[(i + ti) % len(DATED_FORMATS)]
            t0 = start + timedelta(hours=2 * ti)
            meta: dict[str, object]
            if suffix == "ck":
                rec = simulate_stretch(plant, speed_mps=U, duration_s=1800.0, rate_hz=1.0, n_changes=3,
                                       amplitude_deg=5.0, sea="moderate", rng=rng, kp=kp, kd=kd,
                                       course_deg=(40.0 + 50.0 * i) % 360.0, start=t0)
                meta = {"kind": "course_keeping", "date": day, "loading": "laden",
                        "notes": "simulated (seatrial.sim.sample_archive.dated_vessel)"}
            else:
                if side is None:
                    raise ValueError(f"{suffix}: a zigzag needs its first side")
                rec = simulate_zigzag_record(plant, 10.0, 10.0, first_side=side, rate_hz=1.0, n_executes=9,
                                             helmsman_delay_s=(0.5, 3.0), start_heading_deg=(40.0 + 50.0 * i) % 360.0,
                                             rng=rng, speed_mps=U, start=t0)
                meta = {"kind": "zigzag", "rudder_deg": 10.0, "trigger_deg": 10.0, "first_side": "starboard",
                        "date": day, "loading": "laden", "notes": "simulated (seatrial.sim.sample_archive.dated_vessel)"}
            path = _write_record(folder, trial_id, fmt, rec, v)
            write_sidecar(folder / f"{trial_id}.toml", meta)
            trials.append(dict(trial_id=trial_id, file=path.relative_to(out).as_posix(), format=fmt, date=day,
                               kind=meta["kind"], k_prime=kpr, t_prime=tpr, K=plant.K, T=plant.T, rec=rec,
                               size=path.stat().st_size))
    return {"v": v, "kp": kp, "kd": kd, "trials": trials}


def _dated_readme(dated: dict) -> str:
    v, p = dated["v"], dated["v"].particulars
    L = ["## The dated vessel: two years of a fouling hull\n",
         f"`{v.id}/` ({v.name}; L {p['lpp_m']} m, B {p['beam_m']} m, d {p['draught_m']} m, C_B "
         f"{p['block_coefficient']}, {p['speed_kn']} kn = {v.speed_mps:.3f} m/s; autopilot kp {dated['kp']:.3f}, "
         f"kd {dated['kd']:.2f} s; δr {v.delta_r_deg:+.1f}°): on each of seven dates a 30-min 1 Hz course-keeping "
         "record with three ±5° set-course changes in a moderate sea (`seatrial.sim.course_keeping`: wave-frequency "
         "yaw 0.25° rms over 15 components of 7–12 s, a rudder-equivalent disturbance of 0.3° over 30 s), the set "
         "heading logged (NMEA HTD at 1 Hz, or the CSV column `set_heading_deg`), and on three dates a 10/10 zigzag. "
         f"The hull fouls: T' rises {DATED_FOULING_PCT_PER_YEAR:g} % a year from {v.t_prime} (no docking), "
         f"K' stays {v.k_prime} (a stated choice of the simulator, exaggerated so that a two-year sample shows it). "
         "Every sidecar says `loading = \"laden\"`. The trend views (`kt_periods`, `t_prime_trend`, "
         "`course_vs_zigzag`; `seatrial query course_keeping`, `seatrial query kt_trend`) read it.\n",
         "| file | format | kind | date | K' | T' | K [1/s] | T [s] | samples | size [kB] |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for tr in dated["trials"]:
        L.append(f"| `{tr['file']}` | {tr['format']} | {tr['kind']} | {tr['date']} | {tr['k_prime']:.3f} | "
                 f"{tr['t_prime']:.3f} | {tr['K']:.5f} | {tr['T']:.2f} | {tr['rec'].t.size} | {tr['size'] / 1000:.0f} |")
    return "\n".join(L) + "\n"


def _fmt(x, nd=3):
    return "" if x is None else f"{x:.{nd}f}"


def _readme(out: Path, vrows, trials, bad) -> str:
    L = []
    L.append("# sample_trials — a small synthetic sea-trial archive\n")
    L.append("Generated, never edited by hand. Regenerate (deterministic, byte-identical) with\n")
    L.append("```\nmake sample            # = .venv/bin/python -m seatrial.sim.sample_archive sample_trials\n```\n")
    L.append(f"Seed {SEED}. Simulator: `seatrial.sim.simulate` (closed-loop Kempf zigzag of "
             "`seatrial.physics.zigzag`, exact FOH first-order Nomoto plant `T r' + r = K (δ − δr)`, "
             "steering gear 2.32 °/s, helmsman delay drawn uniformly in 0.5–3 s per reversal; "
             "course keeping with a PD autopilot `δ = −kp (ψ − ψref) − kd r` updated every 1 s "
             "with a Gauss–Markov rudder-equivalent disturbance (σ 1°, τ 60 s) and wave-induced yaw "
             "(0.4° over periods 7.5, 9, 11 s) on the gyro). Sensors: heading noise 0.05° (1σ) then "
             "quantised to 0.1°, wrapped to 0..360; rudder noise 0.05°, 0.1° resolution; ROT noise "
             "0.5 °/min, 0.1 °/min resolution; SOG constant (noise 0.02 kn); position by dead reckoning. "
             "Heading written with 2 decimals, rudder and ROT with 1.\n")
    L.append("Vessels 1–3 follow Hasegawa (1980) Table 1 models A, B, C scaled to 150, 276 and 350 m "
             "(beam, draught, rudder area scaled; speed from Table 1's Froude number; `[derivatives]` "
             "and `[resistance]` copied from Table 1 as read from the OCR text: model C's X'vv is "
             "illegible and omitted, B's and C's X'rr are printed without a minus sign and kept so).\n")
    L.append("## Vessels and true parameters\n")
    L.append("| vessel | hull form | Lpp [m] | B [m] | d [m] | C_B | U [kn] | U [m/s] | K' | T' | K [1/s] | T [s] "
             "| δr [°] | autopilot kp | kd [s] |")
    L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in vrows:
        v = r["v"]; p = v.particulars
        L.append(f"| {v.id} | {v.hull_form} | {p['lpp_m']} | {p['beam_m']} | {p['draught_m']} | "
                 f"{p['block_coefficient']} | {p['speed_kn']} | {v.speed_mps:.3f} | {v.k_prime} | {v.t_prime} | "
                 f"{v.K:.5f} | {v.T:.2f} | {v.delta_r_deg:+.1f} | {r['kp']:.3f} | {r['kd']:.2f} |")
    L.append("\nK = K' U / L, T = T' L / U (U = approach speed).\n")
    L.append("## Trials\n")
    L.append("Every trial has a sidecar `<trial_id>.toml` (kind, rudder_deg, trigger_deg, first_side, date; "
             "`format = \"bridgelog_eu\"` for the European logger export). Times: execute instants "
             "(start of each rudder ramp) from the first sample; delays: helmsman reaction after each "
             "trigger crossing.\n")
    L.append("| file | format | kind | δ/ψ trig [°] | first side | rate [Hz] | samples | duration [s] | ψ0 [°] "
             "| executes [s] | helmsman delays [s] | size [kB] |")
    L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for tr in trials:
        rec = tr["rec"]; th = rec.truth
        if th["kind"] == "zigzag":
            ang = f"{th['rudder_deg']:.0f}/{th['trigger_deg']:.0f}"
            side = "starboard" if th["first_side"] > 0 else "port"
            ex = ", ".join(f"{x:.1f}" for x in th["execute_times_s"])
            de = ", ".join(f"{x:.2f}" for x in th["helmsman_delays_s"])
            psi0 = th["psi0_deg"]
        else:
            ang, side, ex, de, psi0 = "—", "—", "—", "—", th["course_deg"]
        L.append(f"| `{tr['file']}` | {tr['format']} | {th['kind']} | {ang} | {side} | {th['rate_hz']:g} | "
                 f"{rec.t.size} | {rec.t[-1]:.1f} | {psi0:.0f} | {ex} | {de} | {tr['size'] / 1000:.0f} |")
    L.append("\n## Bad files (ingest must reject them, with this reason code)\n")
    L.append("| file | expected reason | what it is |")
    L.append("| --- | --- | --- |")
    for p, code, what in bad:
        L.append(f"| `{p.relative_to(out).as_posix()}` | `{code}` | {what} |")
    L.append("\n`unknown-e/` has no vessel.toml: its file is rejected with the vessel.toml reason "
             "(`invalid_vessel_toml` / `unknown_vessel`, whichever the runner uses). "
             "`tanker-c-badcs.nmea` is a real zigzag whose TAG-block times are intact but 80 % of the "
             "sentence checksums are wrong. `container-d-signflip.csv` has a sidecar saying it is a zigzag.\n")
    L.append("## `seatrial run --strict` on this sample exits 3, by design\n")
    L.append("The ledger records every file of the archive, so it rejects 7: the six planted bad files above and "
             "this README.md (`unknown_vessel`: not inside a vessel folder; documentation at the top of an archive "
             "is a file like any other). `seatrial run sample_trials --out out` exits 0 and lists them; with "
             "`--strict` (exit 3 when a file is rejected in the ledger) it exits 3: the sample is there to show "
             "what a rejected file looks like. A nightly job's archive that must pass `--strict` keeps its notes "
             "outside the archive folder. The 7 files and their reason codes:\n")
    rejected = sorted([("README.md", "unknown_vessel")] + [(p.relative_to(out).as_posix(), "unknown_vessel"
                       if p.parent.name == "unknown-e" else code) for p, code, _ in bad])
    L.append("| file | reason code in the ledger |")
    L.append("| --- | --- |")
    for path, code in rejected:
        L.append(f"| `{path}` | `{code}` |")
    L.append("")
    L.append("## Formats\n")
    L.append("See ARCHITECTURE.md \"Raw formats\": `.nmea` NMEA 0183 with TAG blocks (`\\c:<unix s>*hh\\`, CRLF), "
             "`.log` ISO-8601 prefix (LF), `.txt` bare NMEA timed by RMC/ZDA at 1 Hz (CRLF), `.csv` canonical "
             "(`timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn`) or `bridgelog_eu` (sidecar `format`; "
             "`;`, decimal comma, rudder positive = port). NMEA sentences: HDT, ROT, RSA per sample, RMC + VTG "
             "at 1 Hz (RMC + ZDA for bare); talker ids differ per vessel.\n")
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    dated = "--dated" in argv
    argv = [a for a in argv if a != "--dated"]
    out = Path(argv[0] if argv else "sample_trials")
    res = generate(out, dated=dated)
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    print(f"wrote {len(res['trials'])} trials + {len(res['bad'])} bad files for {len(res['vessels'])} vessels "
          f"to {out} ({total / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
