"""One-page HTML reports (`rsb analyze --report`): a title, notes, tables and figures, written with the standard library."""
from __future__ import annotations

from html import escape
from pathlib import Path

STYLE = """body{font-family:sans-serif;max-width:1200px;margin:1.5em auto;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}th,td{border:1px solid #bbb;padding:0.25em 0.7em}
th{background:#eee;text-align:left}td.num{text-align:right;font-variant-numeric:tabular-nums}
img{max-width:100%;border:1px solid #ccc}figcaption{font-size:0.9em;color:#555}"""


def _cell(tag: str, text: str) -> str:
    numeric = tag == "td" and (text.lstrip("-").replace(".", "", 1).isdigit() or text in ("nan", "inf", "-"))
    attr = ' class="num"' if numeric else ""
    return f"<{tag}{attr}>{escape(text)}</{tag}>"


def table_html(caption: str, header: tuple, rows: list) -> str:
    """An HTML table: caption, header cells, then one row per tuple of strings."""
    head = "".join(_cell("th", h) for h in header)
    body = "\n".join("<tr>" + "".join(_cell("td", str(c)) for c in row) + "</tr>" for row in rows)
    return f"<h2>{escape(caption)}</h2>\n<table>\n<tr>{head}</tr>\n{body}\n</table>"


def figure_html(src: str, caption: str) -> str:
    """A figure with a relative image link."""
    return (f'<figure><img src="{escape(src, quote=True)}" alt="{escape(caption, quote=True)}">'
            f"<figcaption>{escape(caption)}</figcaption></figure>")


def write_index(path: Path, title: str, notes: list, tables: list, figures: list) -> Path:
    """Write path: title, notes (lines), tables [(caption, header, rows)], figures [(relative src, caption)]."""
    parts = [f"<h1>{escape(title)}</h1>", "<p>" + "<br>\n".join(escape(n) for n in notes) + "</p>"]
    parts += [table_html(*t) for t in tables]
    parts += [figure_html(*f) for f in figures]
    page = (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{escape(title)}</title>\n"
            f"<style>\n{STYLE}\n</style>\n</head>\n<body>\n" + "\n".join(parts) + "\n</body>\n</html>\n")
    Path(path).write_text(page, encoding="utf-8")
    return Path(path)
