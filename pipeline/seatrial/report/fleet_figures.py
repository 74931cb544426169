"""The fleet report's figures: pure functions, DataFrame in, an inline ``<svg>`` string out.

matplotlib's SVG backend with text as glyph paths, so the page needs no font, no script and
no network (docs/report.md says why); ids are prefixed per figure so several SVGs share one
page, and no date is embedded, so an unchanged database gives the same bytes.
"""

from __future__ import annotations

import hashlib
import html
import io
import multiprocessing
import os
import pickle
import re
from collections.abc import Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd

from seatrial.common.atomic import write_text_atomic
from seatrial.physics.imo import zigzag_label
from seatrial.report.fleet_data import UNKNOWN_LOADING, is_missing

__all__ = ["CACHE_DIR_NAME", "CachedFigures", "FIG_W_IN", "FONT_PT", "LABEL_CHARS", "MAX_LEGEND_VESSELS",
           "MAX_OUTLIER_LABELS", "MAX_TRIAL_BARS", "PARALLEL_MIN_FIGURES", "ensure_cached", "figure_gap_chain",
           "figure_imo_margins", "figure_j_ranking", "figure_key", "figure_kt_dates", "figure_kt_hull_form",
           "figure_svg", "fill_cache", "new_figure", "outlier_vessels", "prune_cache", "render_many", "short_label",
           "zigzag_names"]

_MARKERS = ["o", "s", "^", "D", "v", "P", "X", "<", ">", "h", "*", "p"]
_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
            "#7f7f7f", "#bcbd22"]


#: the longest id a figure prints in full; longer ones are cut in the middle (the tables beside
#: the figures carry the whole id). A 235-character trial id as a tick label took the whole
#: width and made matplotlib's constrained layout give up ("axes sizes collapsed to zero").
LABEL_CHARS = 36


#: the smallest text of a figure [pt]: the page never draws a figure below 1 px per pt (the SVG's
#: min-width, ``figure_svg``), so this is at least 9 px on any screen (a 400 px phone scrolls the figure
#: in its box rather than shrink it)
FONT_PT = 9
#: the width of the page's full-width figures [in] (96 dpi: 576 px; at 1 px per pt, 432 px)
FIG_W_IN = 6.0

#: the most vessels the K′-T′ legend names one by one; a larger fleet's legend names hull forms
MAX_LEGEND_VESSELS = 12
#: the most trials the IMO figure draws one by one; a larger fleet gets one bar pair per vessel
MAX_TRIAL_BARS = 40
#: with at least this many per-vessel figures and more than one usable core, they are drawn in
#: parallel (render_many); each figure is ~0.15 s of matplotlib, a 50-vessel fleet has 100 of them
PARALLEL_MIN_FIGURES = 16


def short_label(text, max_chars: int = LABEL_CHARS) -> str:
    """``text`` as it fits a figure: unchanged up to ``max_chars`` characters, else its start
    and end around an ellipsis (ids differ at either end: ``v0001-…``, ``…-zz20-port``)."""
    text = str(text)
    if len(text) <= max_chars:
        return text
    head = (max_chars - 1) // 2
    return f"{text[:head]}…{text[-(max_chars - 1 - head):]}"


def new_figure(width_in: float, height_in: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=96, layout="constrained")
    return fig


def _ticks(ax) -> None:
    """Tick labels at FONT_PT (matplotlib's default 10 pt is kept for axis labels)."""
    ax.tick_params(labelsize=FONT_PT)


def figure_svg(fig, name: str) -> str:
    """The figure as an inline ``<svg>`` element: no XML prolog, ids prefixed with ``name`` so
    several figures can share a page, a fixed hash salt and no date so the output is reproducible."""
    import matplotlib

    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": name, "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, count=1, flags=re.S)   # RDF block: no use inline
    prefix = re.sub(r"[^A-Za-z0-9_-]", "_", name) + "-"
    text = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = re.sub(r'(xlink:href|href)="#([^"]+)"', lambda m: f'{m.group(1)}="#{prefix}{m.group(2)}"', text)
    text = re.sub(r"url\(#([^)]+)\)", lambda m: f"url(#{prefix}{m.group(1)})", text)
    # scale with the page: keep the viewBox, drop the fixed size in pt
    text = re.sub(r'<svg([^>]*?) width="[^"]+" height="[^"]+"', r'<svg\1', text, count=1)
    # never narrower than 1 px per pt (viewBox units): the smallest text (FONT_PT) stays FONT_PT px;
    # a narrower screen scrolls the figure inside its box (the page's CSS)
    vb = re.search(r'viewBox="[-0-9.]+ [-0-9.]+ ([0-9.]+) [0-9.]+"', text)
    style = f' style="min-width:{float(vb.group(1)):.0f}px"' if vb else ""
    text = text.replace("<svg", f'<svg role="img" aria-label="{html.escape(name)}"{style}', 1)
    return text


def _empty_figure(name: str, message: str) -> str:
    fig = new_figure(6.0, 1.2)
    ax = fig.add_subplot()
    ax.axis("off")
    ax.text(0.5, 0.5, message, ha="center", va="center", fontsize=11, color="#555")
    return figure_svg(fig, name)


def _padded(values) -> tuple[float, float]:
    """Axis limits around ``values``: 10 % of their range on each side, and at least ±5 % of
    the largest magnitude, so near-equal values are drawn as equal."""
    v = pd.to_numeric(pd.Series(values), errors="coerce").dropna()
    lo, hi = float(v.min()), float(v.max())
    pad = max(0.05 * max(abs(lo), abs(hi)), 0.1 * (hi - lo), 1e-3)
    return lo - pad, hi + pad


def figure_kt_hull_form(kt: pd.DataFrame, max_vessels: int = MAX_LEGEND_VESSELS) -> str:
    """K′ [-] against T′ [-] (output-error fits of every zigzag trial), colour = hull form,
    marker = vessel; with more than ``max_vessels`` vessels colour and marker = hull form.
    Columns: vessel_id, hull_form, K_prime, T_prime."""
    name = "fig-kt-hull-form"
    if kt is None or kt.empty:
        return _empty_figure(name, "no zigzag trial with an identified K′, T′")
    fig = new_figure(FIG_W_IN, 4.6)
    ax = fig.add_subplot()
    forms = list(dict.fromkeys(kt["hull_form"]))
    vessels = list(dict.fromkeys(kt["vessel_id"]))
    if len(vessels) <= max_vessels:
        for vi, vid in enumerate(vessels):
            d = kt[kt["vessel_id"] == vid]
            form = d["hull_form"].iloc[0]
            colour = _COLOURS[forms.index(form) % len(_COLOURS)]
            ax.scatter(d["T_prime"], d["K_prime"], marker=_MARKERS[vi % len(_MARKERS)], s=55, color=colour,
                       edgecolor="black", linewidth=0.6, label=f"{short_label(vid)} ({form})", zorder=3)
        legend_title = "vessel (hull form)"
    else:   # a fleet: a marker per vessel (its median), its trials as dots, the outliers named
        med = kt.groupby("vessel_id", sort=False).agg(hull_form=("hull_form", "first"), K_prime=("K_prime", "median"),
                                                     T_prime=("T_prime", "median"))
        for fi, form in enumerate(forms):
            colour = _COLOURS[fi % len(_COLOURS)]
            d = kt[kt["hull_form"] == form]
            ax.scatter(d["T_prime"], d["K_prime"], marker=".", s=8, color=colour, alpha=0.35, zorder=2)
            m = med[med["hull_form"] == form]
            ax.scatter(m["T_prime"], m["K_prime"], marker=_MARKERS[fi % len(_MARKERS)], s=40, color=colour,
                       edgecolor="black", linewidth=0.5, zorder=3,
                       label=f"{short_label(form)} ({len(m)} vessels)")
        for vid in outlier_vessels(med):
            ax.annotate(short_label(vid, 18), (med.loc[vid, "T_prime"], med.loc[vid, "K_prime"]), fontsize=FONT_PT,
                        xytext=(4, 4), textcoords="offset points", zorder=4)
        legend_title = f"hull form: vessel median (marker), trials (dots); {len(vessels)} vessels"
    ax.set_xlabel("T′ = T U / L  [-]")
    ax.set_ylabel("K′ = K L / U  [-]")
    _ticks(ax)
    ax.grid(True, color="#ddd", zorder=0)
    # plain tick values, and no zoom into the noise of near-equal estimates (a "+2" offset and
    # ticks of 0.0002 read as a spread that is not there)
    ax.ticklabel_format(useOffset=False)
    ax.set_xlim(*_padded(kt["T_prime"]))
    ax.set_ylim(*_padded(kt["K_prime"]))
    if len(vessels) <= max_vessels:
        ax.legend(fontsize=FONT_PT, loc="best", title=legend_title, title_fontsize=FONT_PT)
    else:   # below the axes: inside, a fleet's legend hid the markers it names
        fig.legend(*ax.get_legend_handles_labels(), fontsize=FONT_PT, loc="outside lower center", ncol=3,
                   title=legend_title, title_fontsize=FONT_PT, frameon=False)
    ax.set_title("Nomoto indices per zigzag trial (output-error fit)", fontsize=10)
    return figure_svg(fig, name)


#: the most vessels the fleet K′-T′ chart names (the farthest from their hull form first)
MAX_OUTLIER_LABELS = 8


def outlier_vessels(med: pd.DataFrame, max_labels: int = MAX_OUTLIER_LABELS, z: float = 3.0) -> list[str]:
    """The vessels (index of ``med``: per vessel hull_form, median K_prime, T_prime) far from
    their hull form: distance from the hull form's median in robust units (1.4826 MAD per axis,
    at least 2 % of the median) over ``z``; the farthest first, at most ``max_labels``."""
    out = []
    for _form, g in med.groupby("hull_form", sort=False):
        if len(g) < 3:
            continue
        dist = 0.0
        for col in ("K_prime", "T_prime"):
            c = g[col].median()
            scale = max(1.4826 * (g[col] - c).abs().median(), 0.02 * abs(c), 1e-9)
            dist = dist + ((g[col] - c) / scale) ** 2
        dist = dist ** 0.5
        out += [(float(d), vid) for vid, d in dist.items() if d > z]
    return [vid for _, vid in sorted(out, reverse=True)[:max_labels]]


def zigzag_names(rudder, trigger) -> list[str]:
    """The name of each zigzag, rudder/trigger (``seatrial.physics.imo.zigzag_label``: "10/5",
    "20/10", "15/1.4"); "zigzag" when an angle is unknown."""
    return [zigzag_label(None if is_missing(r) else r, None if is_missing(t) else t) or "zigzag"
            for r, t in zip(rudder, trigger)]


def figure_kt_dates(kt_vessel: pd.DataFrame, vessel_id: str) -> str:
    """One vessel's K′ and T′ [-] against the trial date; colour = zigzag (rudder/trigger: 10/5, 20/10),
    marker = loading condition (``unknown`` when the sidecar does not give it)."""
    name = f"fig-kt-dates-{vessel_id}"
    d = kt_vessel.copy()
    d["date"] = pd.to_datetime(d["trial_date"], errors="coerce")
    d = d[d["date"].notna()]
    if d.empty:
        return _empty_figure(name, f"{short_label(vessel_id, 60)}: no dated zigzag trial (sidecar `date`)")
    d["loading"] = d["loading"].fillna(UNKNOWN_LOADING).replace("", UNKNOWN_LOADING)
    d["zz"] = zigzag_names(d["rudder_nominal_deg"], d["trigger_nominal_deg"])
    import matplotlib.dates as mdates

    fig = new_figure(5.0, 2.8)
    axes = fig.subplots(1, 2, sharex=True)
    loads = sorted(set(d["loading"]))
    zzs = sorted(set(d["zz"]))
    for ax, col, label in ((axes[0], "K_prime", "K′ [-]"), (axes[1], "T_prime", "T′ [-]")):
        for zi, zz in enumerate(zzs):
            for li, load in enumerate(loads):
                s = d[(d["zz"] == zz) & (d["loading"] == load)].sort_values("date")
                if s.empty:
                    continue
                # the first zigzag type is drawn largest, so coinciding points stay visible
                ax.plot(s["date"], s[col], marker=_MARKERS[li % len(_MARKERS)], linestyle="-", linewidth=0.8,
                        markersize=11 - 3 * min(zi, 2), color=_COLOURS[zi % len(_COLOURS)],
                        markeredgecolor="black", markeredgewidth=0.5, label=f"{zz}, loading: {load}",
                        zorder=3 + zi)
        ax.set_ylabel(label)
        ax.grid(True, color="#ddd")
        dates = sorted(set(d["date"]))
        if len(dates) <= 6:   # label every trial date
            ax.set_xticks(dates)
        else:
            ax.xaxis.set_major_locator(mdates.AutoDateLocator(minticks=3, maxticks=6))
        ax.xaxis.set_major_formatter(mdates.DateFormatter("%Y-%m-%d"))
        ax.tick_params(labelsize=FONT_PT)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_ylim(*_padded(d[col]))
    if d["date"].nunique() == 1:
        t0 = d["date"].iloc[0]
        for ax in axes:
            ax.set_xlim(t0 - pd.Timedelta(days=15), t0 + pd.Timedelta(days=15))
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=FONT_PT, loc="outside lower center", ncol=2,
               frameon=False)
    fig.suptitle(f"{short_label(vessel_id, 60)}: K′ and T′ by trial date", fontsize=10)
    return figure_svg(fig, name)


def figure_imo_margins(imo: pd.DataFrame, max_bars: int = MAX_TRIAL_BARS) -> str:
    """IMO margin = limit − overshoot [deg] per zigzag trial (first and second overshoot);
    a negative bar fails MSC.137(76). Columns: vessel_id, trial_id, first_margin_deg,
    second_margin_deg. More than ``max_bars`` trials: one bar pair per vessel, its smallest
    margins (a fleet's hundreds of trials made a figure metres tall; the table lists each)."""
    name = "fig-imo-margins"
    d = imo[imo["first_margin_deg"].notna() | imo["second_margin_deg"].notna()] if imo is not None else imo
    if d is None or d.empty:
        return _empty_figure(name, "no zigzag trial with an IMO criterion")
    # trial ids repeat across vessels (every vessel folder may name its logs zz10.nmea): then
    # each bar is named vessel: trial
    same = "vessel_id" in d and d["trial_id"].duplicated().any()
    labels = ([f"{short_label(v, 18)}: {t}" for v, t in zip(d["vessel_id"], d["trial_id"])] if same
              else d["trial_id"])
    per = "per trial"
    if len(d) > max_bars:
        d = (d.groupby("vessel_id", sort=True)[["first_margin_deg", "second_margin_deg"]].min().reset_index())
        worst = d[["first_margin_deg", "second_margin_deg"]].min(axis=1)
        d = d.assign(_w=worst).sort_values(["_w", "vessel_id"], kind="stable").reset_index(drop=True)
        labels, per = d["vessel_id"], "smallest per vessel, worst first"
    n = len(d)
    fig = new_figure(FIG_W_IN, 0.9 + 0.28 * n)
    ax = fig.add_subplot()
    y = list(range(n))
    h = 0.38
    for off, col, lab, hatch in ((-h / 2, "first_margin_deg", "first overshoot", None),
                                 (h / 2, "second_margin_deg", "second overshoot", "///")):
        vals = d[col].astype(float).fillna(0.0).to_numpy()
        colours = ["#d62728" if v < 0 else "#2ca02c" for v in vals]
        ax.barh([yy + off for yy in y], vals, height=h, color=colours, edgecolor="black", linewidth=0.4,
                hatch=hatch, label=lab)
    ax.axvline(0, color="black", linewidth=1)
    ax.set_yticks(y)
    ax.set_yticklabels([short_label(t) for t in labels], fontsize=FONT_PT)
    ax.invert_yaxis()
    ax.set_xlabel(f"margin = IMO limit − overshoot [deg], {per} (< 0: fails)")
    _ticks(ax)
    ax.grid(True, axis="x", color="#ddd")
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(facecolor="#2ca02c", edgecolor="black", label="first overshoot (solid)"),
                       Patch(facecolor="white", edgecolor="black", hatch="///", label="second overshoot (hatched)"),
                       Patch(facecolor="#d62728", edgecolor="black", label="fails")],
              fontsize=FONT_PT, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False)
    return figure_svg(fig, name)


def figure_j_ranking(ranking: pd.DataFrame) -> str:
    """Predicted J [%] per vessel in the ranking's order (``J_given_autopilot``, the ship's own
    autopilot, lowest first), ``J_optimal_autopilot`` beside it. Columns: vessel_id,
    J_given_autopilot, J_optimal_autopilot (view j_ranking)."""
    name = "fig-j-ranking"
    if ranking is None or ranking.empty:
        return _empty_figure(name, "no vessel with a predicted J")
    n = len(ranking)
    fig = new_figure(FIG_W_IN, 0.9 + 0.3 * n)
    ax = fig.add_subplot()
    y = list(range(n))
    h = 0.38
    ax.barh([v - h / 2 for v in y], ranking["J_given_autopilot"].astype(float).fillna(0.0), height=h,
            color="#ff7f0e", edgecolor="black", linewidth=0.4, label="J_given_autopilot (ship's autopilot)")
    ax.barh([v + h / 2 for v in y], ranking["J_optimal_autopilot"].astype(float).fillna(0.0), height=h,
            color="#1f77b4", edgecolor="black", linewidth=0.4, label="J_optimal_autopilot")
    ax.set_yticks(y)
    ax.set_yticklabels([short_label(f"{i + 1}. {v}") for i, v in enumerate(ranking["vessel_id"])], fontsize=FONT_PT)
    ax.invert_yaxis()
    ax.set_xlabel("predicted J  [% of propulsion power lost to steering]")
    _ticks(ax)
    ax.grid(True, axis="x", color="#ddd")
    ax.legend(fontsize=FONT_PT, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False)
    return figure_svg(fig, name)


def figure_gap_chain(chain: pd.DataFrame, vessel_id: str, xmax: float | None = None) -> str:
    """One vessel's model-gap chain: heading RMS error [deg] before and after every step
    (step 0 = first-order Nomoto). Columns: step, effect, gap_before_deg, gap_after_deg.
    ``xmax`` [deg]: the axis's end, the same for every vessel of the fleet (the page passes the
    fleet's largest gap), so a small residual is drawn small."""
    name = f"fig-gaps-{vessel_id}"
    if chain is None or chain.empty:
        return _empty_figure(name, f"{short_label(vessel_id, 60)}: no model-gap chain")
    c = chain.sort_values("step")
    labels = [short_label(f"{int(s)}: {e}") for s, e in zip(c["step"], c["effect"])]
    fig = new_figure(FIG_W_IN, 1.1 + 0.4 * len(c))
    ax = fig.add_subplot()
    y = list(range(len(c)))
    h = 0.38
    ax.barh([v - h / 2 for v in y], c["gap_before_deg"].astype(float).fillna(0.0), height=h, color="#bbbbbb",
            edgecolor="black", linewidth=0.4, label="gap before the step")
    ax.barh([v + h / 2 for v in y], c["gap_after_deg"].astype(float).fillna(0.0), height=h, color="#1f77b4",
            edgecolor="black", linewidth=0.4, label="gap after the step")
    for v, g in zip(y, c["gap_after_deg"]):
        if not is_missing(g):
            ax.text(float(g), v + h / 2, f" {g:.2f}°", va="center", fontsize=FONT_PT)
    ax.set_yticks(y)
    ax.set_yticklabels(labels, fontsize=FONT_PT)
    ax.invert_yaxis()
    ax.set_xlabel("heading RMS error  [deg]")
    ax.grid(True, axis="x", color="#ddd")
    ax.legend(fontsize=FONT_PT, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False)
    _ticks(ax)
    if xmax is not None and xmax > 0:
        ax.set_xlim(0.0, 1.15 * float(xmax))   # room for the value labels
    else:
        ax.margins(x=0.12)
    return figure_svg(fig, name)




def _draw(call):
    fn, args = call
    return fn(*args)


def render_many(calls: list, workers: int | None = None, cache: Path | None = None) -> list[str]:
    """The SVG of each ``(figure_function, args)`` in ``calls``, in order.

    The figure functions are pure (DataFrame in, SVG text out, a fixed hash salt: the same
    bytes in any process), so a fleet's figures are drawn in a pool of ``workers`` processes
    (default: the usable cores, at most 4) when at least ``PARALLEL_MIN_FIGURES`` are to be
    drawn; otherwise, or with ``workers=1``, here. The pool's processes come from a fork
    server (not a fork of the caller, whose DuckDB and executor threads a forked child would
    inherit mid-flight). ``cache``: a folder of figures by input (``figure_key``): a figure
    found there is read, not drawn; the ones drawn are written there."""
    if cache is None:
        return _draw_all(calls, workers)
    return [v if isinstance(v, str) else v.read_text(encoding="utf-8") for v in ensure_cached(calls, cache, workers)]


def _draw_all(calls: list, workers: int | None = None) -> list[str]:
    return list(_drawn(calls, workers))


def _drawn(calls: list, workers: int | None = None) -> Iterator[str]:
    """The SVG of each call, in order, as each is drawn (a pool's results are yielded as they
    come, so a caller that stores them holds one at a time)."""
    n = workers if workers is not None else min(len(os.sched_getaffinity(0)), 4)
    done = 0
    if n > 1 and len(calls) >= PARALLEL_MIN_FIGURES:
        try:
            ctx = multiprocessing.get_context("forkserver")
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
                for svg in ex.map(_draw, calls, chunksize=max(1, len(calls) // (4 * n))):
                    yield svg
                    done += 1
            return
        except (OSError, BrokenProcessPool):  # no pool here (e.g. a __main__ it cannot re-import): draw here
            pass
    for c in calls[done:]:
        yield _draw(c)


def ensure_cached(calls: list, cache: Path, workers: int | None = None) -> list:
    """For each call, the path of its figure in ``cache``, drawing the missing ones
    (``_drawn``: in parallel when there are many) and storing each as it comes; the SVG text
    itself for a figure the cache could not store."""
    keys = [figure_key(c) for c in calls]
    paths = [Path(cache) / f"{k}.svg" for k in keys]
    todo = [i for i, p in enumerate(paths) if not p.is_file()]
    out: list = list(paths)
    for i, svg in zip(todo, _drawn([calls[i] for i in todo], workers)):
        if not _store(cache, keys[i], svg):
            out[i] = svg
    return out


class CachedFigures(Mapping):
    """``(kind, vessel_id) -> SVG`` read from the figure cache on access (values: a path in
    the cache, or the SVG text itself), so a page of hundreds of figures holds one at a time."""

    def __init__(self, entries: dict):
        self._entries = entries

    def __getitem__(self, key):
        v = self._entries[key]
        return v if isinstance(v, str) else Path(v).read_text(encoding="utf-8")

    def __contains__(self, key):
        return key in self._entries

    def __iter__(self):
        return iter(self._entries)

    def __len__(self):
        return len(self._entries)


# ---------------------------------------------------------------------------- the figure cache

#: OUT/report/<this>: one SVG per figure input, so a nightly run redraws only what changed
CACHE_DIR_NAME = ".figures"


def _salt() -> bytes:
    """What a figure depends on besides its inputs: the code of ``seatrial.report`` (the
    figure functions, including the course-keeping and turning sections' and the gap findings'
    table) and of ``seatrial.physics`` (the zigzag names, the counterfactual simulations), and
    matplotlib's version: a change to any of them redraws every figure."""
    from importlib.metadata import PackageNotFoundError, version

    from seatrial import physics

    h = hashlib.sha256()
    for pkg in (Path(__file__).parent, Path(physics.__file__).parent):
        for mod in sorted(pkg.glob("*.py")):
            h.update(mod.name.encode())
            h.update(mod.read_bytes())
    try:
        h.update(version("matplotlib").encode())
    except PackageNotFoundError:  # pragma: no cover - a core dependency
        pass
    return h.digest()


_SALT: bytes | None = None


def _canonical(v):
    """A value as plain data whose pickle depends only on the values (not on how a DataFrame's
    blocks are laid out or which string objects are shared)."""
    if isinstance(v, pd.DataFrame):
        return ("DataFrame", [str(c) for c in v.columns], [str(t) for t in v.dtypes], v.index.tolist(),
                [v[c].tolist() for c in v.columns])
    if isinstance(v, pd.Series):
        return ("Series", str(v.name), str(v.dtype), v.index.tolist(), v.tolist())
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, [_canonical(x) for x in v])
    return v


def figure_key(call) -> str:
    """The cache key of a ``(figure_function, args)``: sha256 of the function's name, its
    arguments' values (``_canonical``, pickled without memo, so equal values give equal
    bytes) and ``_salt``. Equal keys mean the same SVG bytes."""
    global _SALT
    if _SALT is None:
        _SALT = _salt()
    fn, args = call
    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=5)
    p.fast = True  # no memo: the bytes follow the values, not the objects' identity
    p.dump((fn.__module__, fn.__qualname__, _canonical(tuple(args))))
    return hashlib.sha256(_SALT + buf.getvalue()).hexdigest()


def _store(cache: Path, key: str, svg: str) -> bool:
    try:
        write_text_atomic(Path(cache) / f"{key}.svg", svg)
    except OSError:  # a cache that cannot be written only costs the next page its drawing
        return False
    return True


def fill_cache(calls: list, cache: Path, executor, in_flight: int = 8) -> int:
    """Draw the figures of ``calls`` missing from ``cache`` on ``executor`` (any
    concurrent.futures executor: the run's local workers or its Dask cluster) and store each
    as it comes back, with at most ``in_flight`` figures out at a time (so the caller never
    holds more than that many SVGs, whatever the fleet); returns how many were drawn."""
    from concurrent.futures import FIRST_COMPLETED, wait

    todo = [(k, c) for k, c in ((figure_key(c), c) for c in calls) if not (Path(cache) / f"{k}.svg").is_file()]
    pending: dict = {}
    queue = iter(todo)
    for k, c in queue:
        pending[executor.submit(_draw, c)] = k
        if len(pending) >= in_flight:
            break
    while pending:
        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in done:
            _store(cache, pending.pop(fut), fut.result())
            nxt = next(queue, None)
            if nxt is not None:
                pending[executor.submit(_draw, nxt[1])] = nxt[0]
    return len(todo)


def prune_cache(cache: Path, keep: list[str]) -> int:
    """Delete the cached figures not in ``keep`` (the current page's): the cache holds one
    page's figures, not every fleet state ever drawn. Returns how many were deleted."""
    keep_names = {f"{k}.svg" for k in keep}
    n = 0
    try:
        entries = list(Path(cache).iterdir())
    except OSError:
        return 0
    for p in entries:
        if p.name not in keep_names and p.suffix == ".svg":
            p.unlink(missing_ok=True)
            n += 1
    return n
