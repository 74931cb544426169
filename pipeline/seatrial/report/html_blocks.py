"""The fleet report's HTML building blocks: cell text, tables, figures and sections (pure
string functions; report/html.py assembles the page from them, the sections in their own
modules use them directly)."""

from __future__ import annotations

import html
import numbers
from collections.abc import Iterable, Iterator

import numpy as np
import pandas as pd

from seatrial.report.fleet_data import is_missing

__all__ = ["cell_text", "esc", "figure", "fmt_fixed", "fmt_sig", "section", "section_chunks", "table"]

def cell_text(v) -> str:
    """Text of a cell (not escaped): '' for NULL, yes/no, floats to 4 significant digits."""
    if is_missing(v):
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def esc(v) -> str:
    """Escaped text of a cell (``cell_text``)."""
    return html.escape(cell_text(v))


def table(df: pd.DataFrame, columns: list[tuple[str, str]], *, table_id: str | None = None,
          row_class=None, fmt: dict | None = None) -> str:
    """An HTML table of ``df``: ``columns`` = [(column, header)]; ``fmt[column]`` = value -> text
    (already escaped by this function); ``row_class(row)`` = CSS class or ''."""
    fmt = fmt or {}
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in columns)
    body = []
    for _, row in df.iterrows():
        cls = row_class(row) if row_class else ""
        cells = []
        for col, _ in columns:
            v = row[col]
            text = html.escape(fmt[col](v)) if col in fmt and not is_missing(v) else esc(v)
            num = (' class="num"' if isinstance(v, numbers.Number) and not isinstance(v, (bool, np.bool_))
                   else ' class="id"' if col in ("vessel_id", "trial_id", "path")
                   else ' class="text"' if len(text) > 40 else "")
            cells.append(f"<td{num}>{text}</td>")
        tr = f'<tr class="{html.escape(cls)}">' if cls else "<tr>"
        body.append(f'{tr}{"".join(cells)}</tr>')
    tid = f' id="{html.escape(table_id)}"' if table_id else ""
    return f'<table{tid}><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'


def figure(svg: str, fig_id: str, caption: str) -> str:
    return (f'<figure id="{html.escape(fig_id)}" class="fig">{svg}'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def section(sec_id: str, title: str, body: str, intro: str = "") -> str:
    return "".join(section_chunks(sec_id, title, [body], intro))


def section_chunks(sec_id: str, title: str, body: Iterable[str], intro: str = "") -> Iterator[str]:
    """``section`` as pieces: a section of hundreds of figures is written piece by piece, never
    held as one string (the page of a 5000-trial fleet is ~28 MB)."""
    p = f'<p class="intro">{html.escape(intro)}</p>' if intro else ""
    yield f'<section id="{html.escape(sec_id)}"><h2>{html.escape(title)}</h2>{p}'
    yield from body
    yield "</section>"


def fmt_fixed(digits: int):
    return lambda v: f"{float(v):.{digits}f}"


def fmt_sig(digits: int):
    return lambda v: f"{float(v):#.{digits}g}"
