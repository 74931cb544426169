"""Benchmark and statistics of the model-gap workflow (seatrial.gaps).

`python -m bench gaps` (or `python bench/bench_gaps.py [n_seeds [n_null]]`): for the base
model and every effect at several magnitudes, simulate a vessel's zigzag trials
closed-loop with the effect's plant (seatrial.physics.effects), add realistic
noise, run :func:`seatrial.gaps.vessel_gaps` and report the false-positive rate
(40 no-effect vessels), the detection rate per magnitude (10 seeds), the median gap
shrink, the detectability threshold per effect, the pairs of effects of :data:`PAIRS`
(both named within three steps, 10 seeds each) and the time per vessel (also for
sample-archive-like vessels of 4, 8 and 20 zigzags of 15 min at 10 Hz, and for the first
vessels of the nightly fleet, :func:`time_fleet`), and the CPU of vessel_gaps on those fleet
vessels against the code before the compiled cell cores (:data:`BASE_REV`), both in this process
with their reports compared (:func:`cpu_ratio`; issue #14 items 1 and 5).

The synthetic vessels (:func:`synthetic_vessel`, :func:`archive_vessel`) come from
seatrial.sim.gap_cases, which the tests use too.
"""

from __future__ import annotations

import os
import sys
import time

# one core per vessel (the nightly fleet run uses every core with processes): a
# multi-threaded BLAS only spins against the other workers (measured 2x slower)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np

from seatrial.sim.gap_cases import (
    ARCHIVE_SHIPS,
    MAGNITUDES,
    PAIRS,
    archive_vessel,
    synthetic_vessel,
)

#: the documented thresholds (docs/model_gaps.md "Measured"; heading drift on 2 trials has none: its
#: largest magnitude); the magnitudes of the quick bench
DOC_THRESHOLDS = {"neutral_rudder": 0.1, "nonlinear_damping": 0.02, "second_order": 4.0, "dead_time": 0.1,
                  "speed_loss": 0.05, "heading_drift": 2.0, "wave_yaw": 0.05, "course_instability": 0.1}
#: units of the magnitude keywords (figures of bench/results.json)
MAGNITUDE_UNITS = {"delta_r_deg": "deg", "alpha": "s^2/deg^2", "T2": "s", "tau_s": "s", "k_u": "-",
                   "drift_deg_min": "deg/min", "amplitude_deg": "deg", "minus_n1": "-"}


RUNS_4 = ((10.0, 1), (10.0, -1), (20.0, 1), (20.0, -1))  # both amplitudes, both first sides


def run_case(effect, magnitude, seed, runs=((10.0, 1), (20.0, -1))):
    from seatrial.gaps import vessel_gaps

    vessel, trials = synthetic_vessel(effect, magnitude, seed, runs=runs)
    t0 = time.perf_counter()
    rep = vessel_gaps(vessel, trials)
    dt = time.perf_counter() - t0
    base = rep.steps[0]["rms_deg"]
    final = rep.steps[-1]["rms_deg"]
    return rep, dt, base, final


def threshold(rates: dict[float, float], level: float = 0.9) -> float | None:
    """Smallest magnitude from which every stronger magnitude is detected >= level."""
    thr = None
    for mag in sorted(rates, reverse=True):
        if rates[mag] < level:
            break
        thr = mag
    return thr


def time_archive(n_trials: int, seeds, rate_hz: float = 10.0, duration_s: float = 900.0) -> list[float]:
    """CPU time per vessel of sample-archive-like vessels (cargo-a's K, T; delta_r 0 or 0.3)."""
    from seatrial.gaps import vessel_gaps

    K, T, U = ARCHIVE_SHIPS["cargo-a"]
    out = []
    for seed in seeds:
        v, tr = archive_vessel(K, T, 0.3 * (seed % 2), seed, speed_mps=U, rate_hz=rate_hz,
                               n_trials=n_trials, duration_s=duration_s)
        t0 = time.process_time()
        vessel_gaps(v, tr)
        out.append(time.process_time() - t0)
    return out


def fleet_vessels(n_vessels: int, seed: int = 11) -> list[tuple]:
    """(vessel, trials) of the nightly fleet's first ``n_vessels`` vessels (issue #14:
    ``simulate_fleet(root, N, 20, seed, rate_hz=10, duration_s=900, formats=["nmea_tag"])``: 17 zigzags
    each, effects of FLEET_EFFECTS), ingested and detected as a run does; trials as vessel_gaps takes them."""
    import tempfile
    from pathlib import Path

    from seatrial import detect
    from seatrial.ingest import ingest_file
    from seatrial.sim.simulate import simulate_fleet
    from seatrial.vessel import load_sidecar, load_vessel

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        rows = simulate_fleet(tmp, n_vessels, 20, seed, rate_hz=10.0, duration_s=900.0, formats=["nmea_tag"])
        for vid in sorted({r["vessel_id"] for r in rows}):
            vessel = load_vessel(Path(tmp) / vid / "vessel.toml")
            trials = []
            for r in (r for r in rows if r["vessel_id"] == vid and r["kind"] == "zigzag"):
                path = Path(tmp) / r["file"]
                side = path.with_suffix(".toml")
                meta = load_sidecar(side) if side.exists() else None
                frame = ingest_file(path, vessel, meta).frame
                trials.append((r["trial_id"], frame, detect.detect_trial(frame, vessel, meta)))
            out.append((vessel, trials))
    return out


def time_fleet(n_vessels: int, seed: int = 11, vessels: list | None = None) -> list[float]:
    """CPU time per vessel of the nightly fleet's vessels (:func:`fleet_vessels`); only vessel_gaps timed."""
    from seatrial.gaps import vessel_gaps

    out = []
    for vessel, trials in vessels if vessels is not None else fleet_vessels(n_vessels, seed):
        t0 = time.process_time()
        vessel_gaps(vessel, trials)
        out.append(time.process_time() - t0)
    return out


#: main before the compiled cell cores (issue #14 item 1): the reference of :func:`cpu_ratio`
BASE_REV = "61bfee8934554eba1c9a1222a8954e9a7dc51155"
#: the modules of the model-gap step that a revision's copy replaces (pipeline/<name>.py before the
#: src layout of issue #20, pipeline/seatrial/<name>.py after it), in import order
GAP_MODULES = ("physics.cells", "physics.plants", "physics.effects", "physics.gap_fit", "gaps")


#: seatrial.common's modules, which were top-level modules of the package before issue #20
OLD_COMMON_NAMES = ("errors", "rows", "names", "atomic", "resources", "columns", "logs")
#: names a revision's GAP_MODULES import from the shared modules that issue #20's naming rule renamed
#: (module -> {old name: current name}), given to the old code for the time of its import
OLD_NAMES = {"seatrial.physics.nomoto": {"_check_uniform": "check_uniform"}}


def gaps_at_revision(rev: str = BASE_REV):
    """``seatrial.gaps`` as of git revision ``rev``, loaded beside the current one: its modules of
    :data:`GAP_MODULES` from ``git show rev:pipeline/...``, executed under their own names with
    sys.modules and the package attributes swapped for the time of the import (so its gap_fit uses
    its effects and cells), then restored. Everything else (identify, detect, ...) is shared.
    Raises RuntimeError when the revision cannot be read (no git, a shallow clone)."""
    import importlib.util
    import subprocess
    import tempfile
    from pathlib import Path

    import seatrial
    import seatrial.gaps  # noqa: F401 - the current modules first: they are what is restored
    import seatrial.physics  # noqa: F401 - restored below with the other modules

    root = Path(__file__).resolve().parents[1]
    tmp = Path(tempfile.mkdtemp(prefix="seatrial-gaps-"))
    for name in GAP_MODULES:
        for rel in ("pipeline/seatrial/" + name.replace(".", "/") + ".py", "pipeline/" + name.replace(".", "/") + ".py"):
            res = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{rel}"], capture_output=True, text=True)
            if res.returncode == 0:
                break
        if res.returncode != 0:
            raise RuntimeError(f"cannot read {rel} at {rev}: {res.stderr.strip()}")
        (tmp / (name + ".py")).write_text(res.stdout)
    full = ["seatrial." + n for n in GAP_MODULES]
    # a revision before the src layout imports the shared utilities by their old names
    aliases = {f"seatrial.{m}": importlib.import_module(f"seatrial.common.{m}") for m in OLD_COMMON_NAMES
               if f"seatrial.{m}" not in sys.modules}
    sys.modules.update(aliases)
    renamed = []
    for modname, names in OLD_NAMES.items():
        m = importlib.import_module(modname)
        for old, new in names.items():
            if not hasattr(m, old):
                setattr(m, old, getattr(m, new))
                renamed.append((m, old))
    saved = {n: sys.modules.get(n) for n in full}
    attrs = {n: getattr(sys.modules[n.rpartition(".")[0]], n.rpartition(".")[2], None) for n in full}
    mod = None
    try:
        for n, short in zip(full, GAP_MODULES):
            spec = importlib.util.spec_from_file_location(n, tmp / (short + ".py"))
            mod = importlib.util.module_from_spec(spec)
            sys.modules[n] = mod
            setattr(sys.modules[n.rpartition(".")[0]], n.rpartition(".")[2], mod)
            spec.loader.exec_module(mod)
    finally:
        for m, old in renamed:
            delattr(m, old)
        for n in aliases:
            sys.modules.pop(n, None)
        for n in full:
            if saved[n] is None:
                sys.modules.pop(n, None)
            else:
                sys.modules[n] = saved[n]
            setattr(sys.modules[n.rpartition(".")[0]], n.rpartition(".")[2], attrs[n])
    return mod


def _same_report(a, b) -> bool:
    """The two GapReports' rows (NaN equal to NaN), narratives and simulations are identical."""
    if a.narrative != b.narrative or a.effects != b.effects or len(a.rows) != len(b.rows):
        return False
    for ra, rb in zip(a.rows, b.rows):
        if ra.keys() != rb.keys() or any(not (ra[k] == rb[k] or (ra[k] != ra[k] and rb[k] != rb[k])) for k in ra):
            return False
    return all(np.array_equal(a.simulations[t][k], b.simulations[t][k]) for t in a.simulations for k in a.simulations[t])


def cpu_ratio(vessels: list, rounds: int, rev: str = BASE_REV) -> dict:
    """CPU (time.process_time) of vessel_gaps per round over ``vessels``, the code at ``rev``
    (:func:`gaps_at_revision`) against the current one, alternating per vessel in one process
    (which goes first alternates per round: the machine is shared, so medians of rounds).
    Returns the medians [s], their ratio old/new, the per-round figures, and whether every
    vessel's rows, narrative and simulations were identical."""
    from seatrial import gaps as new

    old = gaps_at_revision(rev)
    per = {"old": [], "new": []}
    same = True
    for r in range(rounds):
        tot = {"old": 0.0, "new": 0.0}
        order = (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old))
        for vessel, trials in vessels:
            rep = {}
            for name, mod in order:
                t0 = time.process_time()
                rep[name] = mod.vessel_gaps(vessel, trials)
                tot[name] += time.process_time() - t0
            same = same and _same_report(rep["old"], rep["new"])
        per["old"].append(tot["old"]); per["new"].append(tot["new"])
    mo, mn = float(np.median(per["old"])), float(np.median(per["new"]))
    return {"old_s": mo, "new_s": mn, "ratio": mo / mn, "rounds_old_s": per["old"], "rounds_new_s": per["new"],
            "identical": same, "rev": rev}


def main(n_seeds: int | None = None, n_null: int | None = None, quick: bool = False) -> list[dict]:
    """Print the measurements (module docstring) and return them as bench.results figures.
    quick: each effect at its documented threshold only (DOC_THRESHOLDS; heading drift on 4 trials at
    1 deg/min), 2 seeds per magnitude and pair, 8 no-effect vessels, archive timings on 2 vessels each
    (the full bench: 10 seeds, 40 no-effect vessels, the figures of docs/model_gaps.md)."""
    from bench.results import figure

    n_seeds = n_seeds or (2 if quick else 10)
    n_null = n_null or (8 if quick else 40)
    figs: list[dict] = []
    t_start = time.perf_counter()
    times = []
    fp, fp_named = 0, {}
    for seed in range(n_null):
        rep, dt, *_ = run_case(None, 0.0, 1000 + seed)
        times.append(dt)
        fp += bool(rep.effects)
        for e in rep.effects[:1]:
            fp_named[e] = fp_named.get(e, 0) + 1
    print(f"no effect: {fp}/{n_null} vessels named an effect (false-positive rate {fp / n_null:.1%}) "
          f"{fp_named}", flush=True)
    figs.append(figure("gaps.false_positive_rate", fp / n_null, "fraction", n=n_null, seeds="1000+",
                       named=fp_named))
    print(f"hidden effects, {n_seeds} seeds per magnitude (2 trials 10/10 stbd + 20/20 port, 2 Hz):")
    thresholds = {}
    mags_of = {e: (km[0], (DOC_THRESHOLDS[e],) if quick else km[1]) for e, km in MAGNITUDES.items()}
    sweeps = [(e, km, ((10.0, 1), (20.0, -1)), "") for e, km in mags_of.items()]
    sweeps.append(("heading_drift", (MAGNITUDES["heading_drift"][0], (1.0,) if quick else MAGNITUDES["heading_drift"][1]),
                   RUNS_4, " (4 trials)"))
    for effect, (key, mags), runs, tag in sweeps:
        if tag:
            print(f"heading drift on 4 trials (10/10 and 20/20, both first sides), {n_seeds} seeds:")
        rates = {}
        for mag in mags:
            hit, anywhere, shrink = 0, 0, []
            named = {}
            for seed in range(n_seeds):
                rep, dt, base, final = run_case(effect, mag, 2000 + seed, runs)
                times.append(dt)
                hit += bool(rep.effects) and rep.effects[0] == effect
                anywhere += effect in rep.effects
                for e in rep.effects[:1]:
                    named[e] = named.get(e, 0) + 1
                shrink.append(1 - final / base)
            rates[mag] = hit / n_seeds
            figs.append(figure(f"gaps.named_first.{effect}{'.4_trials' if tag else ''}.{key}={mag:g}",
                               hit / n_seeds, "fraction", n=n_seeds, seeds="2000+",
                               named_any_step=anywhere / n_seeds, median_shrink=float(np.median(shrink))))
            print(f"  {effect:18s} {key}={mag:<6g} named first {hit}/{n_seeds}, at any step {anywhere}/{n_seeds}  "
                  f"median shrink {np.median(shrink):.0%}  first named {named}", flush=True)
        thresholds[effect + tag] = (key, threshold(rates))
    print(f"pairs of effects at twice their single thresholds, {n_seeds} seeds each "
          "(both named within the first three steps):")
    for pair, mags in PAIRS:
        hit, named = 0, {}
        for seed in range(n_seeds):
            rep, dt, base, final = run_case(pair, mags, 3000 + seed)
            times.append(dt)
            hit += set(pair) <= set(rep.effects[:3])
            named[rep.effects[:3]] = named.get(rep.effects[:3], 0) + 1
        print(f"  {' + '.join(pair):34s} {mags}: both named {hit}/{n_seeds} {named}", flush=True)
        figs.append(figure(f"gaps.pair_both_named.{'+'.join(pair)}", hit / n_seeds, "fraction", n=n_seeds,
                           seeds="3000+", magnitudes=list(mags)))
    print("detectability thresholds (smallest magnitude from which all stronger ones are named first "
          "in >= 90 % of seeds):")
    for effect, (key, thr) in thresholds.items():
        print(f"  {effect:30s} {key} >= {thr if thr is not None else 'none of the magnitudes'}")
        figs.append(figure(f"gaps.threshold.{effect.replace(' (4 trials)', '.4_trials')}.{key}", thr,
                           MAGNITUDE_UNITS.get(key, ""), level=0.9, n=n_seeds,
                           note="None: no tested magnitude from which all stronger ones are named first"))
    t = np.asarray(times)
    print(f"time per vessel (2 trials, 2 Hz, wall): median {np.median(t):.2f} s, max {t.max():.2f} s")
    figs.append(figure("gaps.time_per_vessel.2_trials_2hz.median", float(np.median(t)), "s", clock="wall",
                       n=int(t.size), max=float(t.max())))
    sizes = ((4, range(2)), (8, range(2)), (20, range(2))) if quick else ((4, range(6)), (8, range(6)), (20, range(2)))
    for n_tr, seeds in sizes:
        ta = np.asarray(time_archive(n_tr, seeds))
        print(f"time per vessel ({n_tr} zigzags x 15 min at 10 Hz, CPU, one BLAS thread): "
              f"median {np.median(ta):.2f} s, max {ta.max():.2f} s", flush=True)
        figs.append(figure(f"gaps.time_per_vessel.{n_tr}_zigzags_15min_10hz.median", float(np.median(ta)), "s",
                           clock="process CPU", n=len(ta), max=float(ta.max()), blas_threads=1,
                           vessels="cargo-a, delta_r 0 / 0.3 (time_archive)"))
    fleet = fleet_vessels(2 if quick else 10)
    tf = np.asarray(time_fleet(len(fleet), vessels=fleet))
    print(f"time per vessel (fleet vessels, 17 zigzags x 15 min at 10 Hz, CPU, one BLAS thread): "
          f"median {np.median(tf):.2f} s, max {tf.max():.2f} s", flush=True)
    figs.append(figure("gaps.time_per_vessel.fleet_17_zigzags_15min_10hz.median", float(np.median(tf)), "s",
                       clock="process CPU", n=len(tf), max=float(tf.max()), blas_threads=1,
                       vessels="simulate_fleet(seed 11, nmea_tag) first vessels (time_fleet)"))
    try:
        cr = cpu_ratio(fleet, 2 if quick else 5)
    except RuntimeError as exc:  # no git history here: the ratio cannot be measured
        print(f"CPU ratio against {BASE_REV[:10]}: not measured ({exc})")
    else:
        print(f"vessel_gaps CPU on {len(fleet)} fleet vessels, {BASE_REV[:10]} (NumPy cell cores) / now, "
              f"same process, alternating, median of {len(cr['rounds_new_s'])} rounds: "
              f"{cr['old_s']:.2f} s / {cr['new_s']:.2f} s = {cr['ratio']:.2f}x; rows, narratives and "
              f"simulations {'identical' if cr['identical'] else 'DIFFER'}", flush=True)
        figs.append(figure("gaps.cpu_ratio_vs_base.fleet_17_zigzags_15min_10hz", cr["ratio"], "x",
                           clock="process CPU", n=len(fleet), rounds=len(cr["rounds_new_s"]), base_rev=BASE_REV,
                           old_s=cr["old_s"], new_s=cr["new_s"], identical=cr["identical"], blas_threads=1))
    print(f"bench wall time {time.perf_counter() - t_start:.0f} s")
    return figs


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
