"""A self-contained HTML page: CSS inline, images and videos as ``data:`` URIs, no script.

The page's Content-Security-Policy allows nothing but inline styles and ``data:`` images and
media, so a page built here loads nothing from anywhere, online or off. Every text is escaped;
:class:`Markup` marks a fragment built here as already safe.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Iterable, Sequence

CSP = "default-src 'none'; img-src data:; media-src data:; style-src 'unsafe-inline'"

STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0; color: #1d2330;
       background: #f6f7f9; }
main { max-width: 1180px; margin: 0 auto; padding: 16px 24px 48px; }
h1 { font-size: 22px; margin: 12px 0 4px; }
h2 { font-size: 18px; margin: 28px 0 8px; border-bottom: 1px solid #d5d9e0; padding-bottom: 4px; }
h3 { font-size: 15px; margin: 18px 0 6px; }
p.note, figcaption, .meta { color: #5a6272; font-size: 12.5px; }
table { border-collapse: collapse; margin: 6px 0 12px; background: #fff; font-size: 13px; }
th, td { border: 1px solid #d5d9e0; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eceff4; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.ref td { background: #fff8e1; }
figure { margin: 8px 0 16px; }
img { max-width: 100%; height: auto; background: #fff; }
.cards { display: flex; flex-wrap: wrap; gap: 16px; }
.card { background: #fff; border: 1px solid #d5d9e0; border-radius: 6px; padding: 10px 12px; }
.card .media { display: flex; gap: 12px; align-items: flex-start; flex-wrap: wrap; }
video { background: #000; image-rendering: pixelated; }
nav ul { margin: 6px 0; padding-left: 20px; }
nav a, nav a:visited { color: #2456a6; }
.card { max-width: 1130px; }
code { background: #eceff4; padding: 0 3px; border-radius: 3px; }
"""


class Markup(str):
    """HTML that is inserted as it is (built by the functions here)."""


def esc(value: object) -> Markup:
    return value if isinstance(value, Markup) else Markup(html.escape(str(value), quote=True))


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def tag(name: str, body: object = "", **attrs: object) -> Markup:
    """``<name attr="...">body</name>``; an attribute given True is written bare, None left out
    (a trailing underscore is dropped: ``class_``)."""
    parts = [name]
    for key, value in attrs.items():
        key = key.rstrip("_").replace("_", "-")
        if value is True:
            parts.append(key)
        elif value is not None and value is not False:
            parts.append(f'{key}="{html.escape(str(value), quote=True)}"')
    return Markup(f"<{' '.join(parts)}>{esc(body)}</{name}>")


def join(parts: Iterable[object]) -> Markup:
    return Markup("".join(esc(p) for p in parts))


def image(png: bytes, alt: str, caption: str | None = None, width: int | None = None) -> Markup:
    img = Markup(f'<img src="{data_uri(png, "image/png")}" alt="{html.escape(alt)}"')
    img = Markup(img + (f' width="{int(width)}"' if width else "") + ">")
    return tag("figure", join([img, tag("figcaption", caption)]) if caption else img)


def video(data: bytes, mime: str, title: str, width: int | None = None) -> Markup:
    """An inline video that plays, muted, in a loop (browsers autoplay only muted videos)."""
    size = f' width="{int(width)}"' if width else ""
    return Markup(
        f'<video controls muted loop autoplay playsinline preload="auto"{size} '
        f'title="{html.escape(title)}" src="{data_uri(data, mime)}"></video>'
    )


def table(
    headers: Sequence[object],
    rows: Iterable[Sequence[object]],
    numeric: Sequence[bool] | None = None,
    row_classes: Sequence[str | None] | None = None,
) -> Markup:
    """A table; ``numeric[i]`` right-aligns column i, ``row_classes[j]`` is row j's class."""
    head = tag("tr", join(tag("th", h) for h in headers))
    body = []
    for j, row in enumerate(rows):
        cells = [
            tag("td", c, class_="num" if numeric and i < len(numeric) and numeric[i] else None)
            for i, c in enumerate(row)
        ]
        cls = row_classes[j] if row_classes and j < len(row_classes) else None
        body.append(tag("tr", join(cells), class_=cls))
    return tag("table", join([tag("thead", head), tag("tbody", join(body))]))


def page(title: str, body: Iterable[object], lang: str = "en") -> str:
    """The whole document."""
    head = join(
        [
            Markup('<meta charset="utf-8">'),
            Markup(f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'),
            Markup('<meta name="viewport" content="width=device-width, initial-scale=1">'),
            Markup('<link rel="icon" href="data:,">'),  # no favicon request
            tag("title", title),
            tag("style", Markup(STYLE)),
        ]
    )
    return (
        f'<!DOCTYPE html>\n<html lang="{lang}">\n<head>{head}</head>\n'
        f"<body><main>{join(body)}</main></body>\n</html>\n"
    )
