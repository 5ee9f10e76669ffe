"""Reports as one mechanism: a report is a list of :class:`Section` s, each computing JSON-able results, drawing
its figures and rendering its Markdown, and one writer turns the Markdown into a self-contained HTML page.

Every section computes before any draws or renders, so a figure or a paragraph may use another section's
results. The harvest report (:mod:`piezonav.harvest.report.document`) and the reproduction report
(:mod:`piezonav.experiments.reproduction_report`) are built this way.
"""

from __future__ import annotations

import base64
import html
import os
import re
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piezonav.files import atomic_write_bytes


@dataclass(frozen=True)
class Section:
    """One part of a report, for a report-wide context ``ctx`` (what the report is about: a study, a results
    directory): ``compute(ctx)`` → results (a dict merged into the report's; JSON-able), ``figures(ctx, res,
    fig_dir)`` → {figure name: path relative to the report}, ``markdown(ctx, res, figs)`` → lines. Each part is
    optional."""

    name: str
    compute: Callable[[Any], dict] | None = None
    figures: Callable[[Any, dict, Path], dict[str, str]] | None = None
    markdown: Callable[[Any, dict, dict[str, str]], list[str]] | None = None


def map_threads(fn: Callable[[Any], Any], items: Sequence, workers: int = 1) -> list:
    """``[fn(item) for item in items]``, up to ``workers`` at once in threads, in the items' order; the first
    item's exception (in order) is raised. Worth it where ``fn`` spends its time in XLA runs or LAPACK calls,
    which release the GIL: two of the report's circuit missions in two threads take the wall time of one."""
    if workers <= 1 or len(items) <= 1:
        return [fn(item) for item in items]
    with ThreadPoolExecutor(min(workers, len(items))) as pool:
        return list(pool.map(fn, items))


def compute_sections(sections: Sequence[Section], ctx: Any, workers: int = 1) -> dict:
    """The results of every section merged into one dict in the sections' order (a key twice is an error), up to
    ``workers`` sections computing at once (:func:`map_threads`; the same results whatever the count)."""
    res: dict = {}
    parts = map_threads(lambda s: s.compute(ctx) if s.compute else {}, sections, workers)
    for s, part in zip(sections, parts, strict=True):
        if clash := set(part) & set(res):
            raise RuntimeError(f"report section {s.name!r} recomputes {sorted(clash)}")
        res |= part
    return res


def draw_sections(sections: Sequence[Section], ctx: Any, res: dict, fig_dir: Path) -> dict[str, str]:
    """Every section's figures, drawn into ``fig_dir`` (created)."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    figs: dict[str, str] = {}
    for s in sections:
        figs |= s.figures(ctx, res, fig_dir) if s.figures else {}
    return figs


def render_sections(sections: Sequence[Section], ctx: Any, res: dict, figs: dict[str, str]) -> str:
    """The report's Markdown: every section's lines, in order."""
    return "\n".join(line for s in sections if s.markdown for line in s.markdown(ctx, res, figs))


def slug(title: str) -> str:
    """The anchor of a heading (lower case, words joined by '-'); the table of contents links to it."""
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


# ── html ──

def _inline(text: str) -> str:
    t = html.escape(text, quote=False)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"\[([^\]]+)\]\((#[a-z0-9-]+)\)", r'<a href="\2">\1</a>', t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def markdown_to_html(md: str, base: Path) -> str:
    """Self-contained HTML for the Markdown this module writes (headings with anchors, tables, lists, images)."""
    body, table, in_list = [], [], False

    def flush_table():
        if table:
            rows = [r for r in table if not re.fullmatch(r"\|(-+:?\|)+", r.replace(" ", ""))]
            cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
            head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
            rest = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in cells[1:])
            body.append(f"<table><tr>{head}</tr>{rest}</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if in_list and not line.startswith("- "):
            body.append("</ul>")
            in_list = False
        if m := re.match(r"^(#+) (.*)", line):
            n = min(len(m.group(1)), 6)
            body.append(f'<h{n} id="{slug(m.group(2))}">{_inline(m.group(2))}</h{n}>')
        elif m := re.match(r"^!\[(.*?)\]\((.*?)\)", line):
            data = base64.b64encode((base / m.group(2)).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("- "):
            if not in_list:
                body.append("<ul>")
                in_list = True
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    if in_list:
        body.append("</ul>")
    style = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4;color:#222}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}"
             "th{background:#f3f3f3}img{max-width:100%}h1,h2{border-bottom:1px solid #ddd}h2{margin-top:1.6em}"
             "code{background:#f5f5f5;padding:0 3px}a{color:#0645ad}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>piezonav report</title><style>{style}</style></head>" \
           f"<body>{''.join(body)}</body></html>"


# ── tables and figures ──


def md_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table (cells rendered with ``str``)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def new_figure(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (7.0, 4.0), **subplots_kw):
    """``(figure, axes)`` like ``pyplot.subplots`` but without pyplot: no global figure registry and no backend
    to select — the figure gets its own Agg canvas (which also measures text, for label placement). ``nrows =
    0``: no axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, (fig.subplots(nrows, ncols, **subplots_kw) if nrows else None)


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> None:
    """Save a Matplotlib figure as PNG atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())
