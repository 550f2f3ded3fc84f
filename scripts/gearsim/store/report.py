"""The index page of a results folder (``./scripts/gear report OUT``).

Writes ``OUT/index.html`` linking every figure found under ``OUT`` (``*.png``, newest layout
first: the main job's sweep and plane, then anything else), each with the settings of its
``meta.json`` or the plane store's attributes when present and, for sweeps and planes, the
class counts of its ``summary.csv`` / ``plane.csv`` (a basin map: its attractors, from
``attractors.csv``; a continuation: its bifurcations, from ``bifurcations.csv``); at the top,
a table of the class counts of every sweep (per direction) and plane, of the attractors of
every basin map and of the bifurcations of every continuation by type. Self-contained, no
network resources.
"""

from __future__ import annotations

import csv
import html
import json
import pathlib
from collections import Counter

from .. import atomic


def _tally(csv_path: pathlib.Path) -> dict[str, Counter[str]]:
    """Class counts of a summary.csv (per sweep direction) or plane.csv (key ""), periodic
    classes by period (P1, P2, …)."""
    counts: dict[str, Counter[str]] = {}
    with csv_path.open(newline="") as f:
        for row in csv.DictReader(f):
            cls = row.get("class", "")
            period = row.get("period", "")
            key = row.get("direction", "")
            counts.setdefault(key, Counter())[f"P{period}" if cls == "P" and period else cls] += 1
    return counts


def _text(counts: Counter[str]) -> str:
    """'P1: 12, chaos: 3, …', most frequent first."""
    return ", ".join(f"{k}: {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))


def _counts(csv_path: pathlib.Path) -> str:
    """Class counts of a summary.csv or plane.csv, as 'P1: 12, chaos: 3, …' (a sweep's
    directions one after another)."""
    tally = _tally(csv_path)
    if list(tally) == [""]:
        return _text(tally[""])
    total = sum(tally.values(), Counter())
    return "; ".join([f"{d}: {_text(c)}" for d, c in tally.items()] +
                     ([f"all: {_text(total)}"] if len(tally) > 1 else []))


def _settings(folder: pathlib.Path) -> str:
    """The settings of a result folder: a sweep's (or preset's) meta.json, a plane's block
    store manifest (blocks/plane.json)."""
    for meta in (folder / "meta.json", folder / "blocks" / "plane.json"):
        if meta.exists():
            break
    else:
        return ""
    try:
        data = json.loads(meta.read_text())
    except json.JSONDecodeError:
        return ""
    keep = {k: v for k, v in data.items() if not isinstance(v, (dict, list))
            or k in ("set", "settings")}
    return html.escape(json.dumps(keep, indent=1, ensure_ascii=False)[:1500])


def _attractors(csv_path: pathlib.Path) -> tuple[int, str]:
    """(cells, 'A1 P2 (λ₁ = -0.0002): 29 cells; …') of a basin map's attractors.csv."""
    total, parts = 0, []
    with csv_path.open(newline="") as f:
        for row in csv.DictReader(f):
            cells = int(row.get("cells") or 0)
            total += cells
            label = f"P{row['period']}" if row.get("class") == "P" else row.get("class", "")
            lam = row.get("lle", "nan")
            lam = "" if lam in ("", "nan") else f" (λ₁ = {float(lam):+.3g})"
            parts.append(f"{row.get('attractor', '')} {label}{lam}: {cells} cells")
    basins = csv_path.with_name("basins.csv")
    if basins.exists():  # every cell, the unassigned ones included
        with basins.open(newline="") as f:
            total = sum(1 for _ in csv.DictReader(f))
    return total, "; ".join(parts)


def _bifurcations(csv_path: pathlib.Path) -> list[tuple[str, str, str]]:
    """(type, value, period) of each event of a continuation's bifurcations.csv."""
    with csv_path.open(newline="") as f:
        return [(r.get("type", ""), r.get("value", ""), r.get("period", ""))
                for r in csv.DictReader(f)]


def _summary(out: pathlib.Path) -> list[str]:
    """The class counts of every sweep (summary.csv) and plane (plane.csv) under ``out``, as
    an HTML table."""
    rows = []
    for path in sorted(out.rglob("summary.csv")) + sorted(out.rglob("plane.csv")):
        if path.parent.name == "blocks":
            continue
        kind = "sweep" if path.name == "summary.csv" else "plane"
        for key, counts in _tally(path).items():
            rel = html.escape(str(path.parent.relative_to(out)))
            what = f"{kind} ({html.escape(key)})" if key else kind
            rows.append(f"<tr><td><a href='#{rel}'>{rel}</a></td><td>{what}</td>"
                        f"<td>{sum(counts.values())}</td><td>{html.escape(_text(counts))}</td></tr>")
    for path in sorted(out.rglob("attractors.csv")):
        rel = html.escape(str(path.parent.relative_to(out)))
        cells, text = _attractors(path)
        rows.append(f"<tr><td><a href='#{rel}'>{rel}</a></td><td>basins (attractors)</td>"
                    f"<td>{cells}</td><td>{html.escape(text)}</td></tr>")
    for path in sorted(out.rglob("bifurcations.csv")):
        rel = html.escape(str(path.parent.relative_to(out)))
        events = _bifurcations(path)
        kinds = Counter(e[0] for e in events)
        rows.append(f"<tr><td><a href='#{rel}'>{rel}</a></td><td>continuation (bifurcations)"
                    f"</td><td>{len(events)}</td><td>"
                    f"{html.escape(', '.join(f'{k}: {n}' for k, n in sorted(kinds.items())))}"
                    "</td></tr>")
    if not rows:
        return []
    return ["<h2>Class counts</h2>",
            "<table><tr><th>folder</th><th>kind</th><th>cells / values</th><th>classes</th></tr>",
            *rows, "</table>"]


def write_index(out: pathlib.Path, title: str = "CombiningGear results") -> pathlib.Path:
    """Writes ``out/index.html`` and returns its path."""
    figures = sorted(out.rglob("*.png"), key=lambda p: (len(p.relative_to(out).parts), str(p)))
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
        "img{max-width:100%;border:1px solid #ccc}pre{background:#f6f6f6;padding:.5em;"
        "font-size:80%;overflow:auto}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
        "padding:.2em .5em;text-align:left}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        *_summary(out),
    ]
    for fig in figures:
        rel = fig.relative_to(out)
        folder = fig.parent
        anchor = html.escape(str(folder.relative_to(out)))
        parts.append(f"<h2 id='{anchor}'>{html.escape(str(rel))}</h2>")
        parts.append(f"<p><a href='{html.escape(str(rel))}'><img src='{html.escape(str(rel))}'></a></p>")
        for name in ("summary.csv", "plane.csv"):
            if (folder / name).exists():
                parts.append(f"<p><b>{name}</b>: {html.escape(_counts(folder / name))}</p>")
        if (folder / "bifurcations.csv").exists():
            items = "; ".join(f"{t} at {float(v):.6g} (Period-{k})"
                              for t, v, k in _bifurcations(folder / "bifurcations.csv"))
            parts.append(f"<p><b>bifurcations.csv</b>: {html.escape(items or 'none found')}"
                         "</p>")
        if (folder / "attractors.csv").exists():
            text = _attractors(folder / "attractors.csv")[1]
            parts.append(f"<p><b>attractors.csv</b>: {html.escape(text)}</p>")
        settings = _settings(folder)
        if settings:
            parts.append(f"<pre>{settings}</pre>")
        data = [p.name for p in sorted(folder.iterdir()) if p.suffix in {".csv", ".nc", ".json"}]
        if data:
            links = " · ".join(f"<a href='{html.escape(str((folder / d).relative_to(out)))}'>{d}</a>" for d in data)
            parts.append(f"<p>data: {links}</p>")
    parts.append("</body></html>")
    index = out / "index.html"
    atomic.write_text(index, "\n".join(parts))
    return index
