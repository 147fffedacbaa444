"""A small document model rendered to both Markdown and self-contained HTML.

The demo report is built once as a list of blocks and written twice: ``report.md`` (PNGs
referenced beside it) and ``report.html`` (PNGs embedded as data URIs, so the single file
can be mailed or opened anywhere). No Markdown library needed.
"""

from __future__ import annotations

import base64
import html
import re
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2

    @property
    def anchor(self) -> str:
        """The heading's id: GitHub's slug of its text, so ``#anchor`` links work in both renderings."""
        return slug(self.text)


def slug(text: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens.

    >>> slug("Collision prediction: reversibility vs Q-learning (Fig. 4.4)")
    'collision-prediction-reversibility-vs-q-learning-fig-44'
    """
    text = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return text.replace(" ", "-")


@dataclass(frozen=True)
class Contents:
    """A table of contents: a link to every heading of ``level`` that follows."""

    level: int = 2


@dataclass(frozen=True)
class Bullets:
    """A bulleted list; each item is inline text (`code`, *em*, **bold**, [text](href))."""

    items: tuple[str, ...]


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


#: the mark of a number to doubt (a large spread, too few runs); a cell holding it is highlighted
FLAG = "⚠"


@dataclass(frozen=True)
class Image:
    path: Path  # absolute path of the PNG
    caption: str  # what to look at (shown under the picture)
    alt: str = ""  # the alternative text (default: the caption)
    small: bool = False  # half the width (side by side in HTML)


@dataclass(frozen=True)
class Code:
    text: str


Block = Heading | Paragraph | Table | Image | Code | Contents | Bullets


def _contents(blocks: Sequence[Block], level: int) -> list[Heading]:
    return [b for b in blocks if isinstance(b, Heading) and b.level == level]


def to_markdown(blocks: Sequence[Block], base: Path) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}\n")
        elif isinstance(b, Contents):
            out.append("\n".join(f"- [{h.text}](#{h.anchor})" for h in _contents(blocks, b.level)) + "\n")
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {item}" for item in b.items) + "\n")
        elif isinstance(b, Paragraph):
            out.append(f"{b.text}\n")
        elif isinstance(b, Table):
            out.append("| " + " | ".join(b.header) + " |")
            out.append("|" + "---|" * len(b.header))
            out.extend("| " + " | ".join(r) + " |" for r in b.rows)
            out.append("")
        elif isinstance(b, Image):
            rel = b.path.relative_to(base) if b.path.is_relative_to(base) else b.path
            out.append(f"![{b.alt or b.caption}]({rel.as_posix()})\n\n*{b.caption}*\n")
        elif isinstance(b, Code):
            out.append(f"```bash\n{b.text}\n```\n")
    return "\n".join(out)


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;color:#222}
.wide{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;margin:1rem 0}td,th{border:1px solid #ccc;padding:.3rem .6rem;text-align:left}
th{background:#f3f3f3}td.flag{background:#fff3cd}
pre{background:#f6f8fa;padding:.8rem;white-space:pre-wrap;overflow-wrap:anywhere;max-width:100%;box-sizing:border-box}
figure{margin:1.5rem 0}img{max-width:100%;height:auto;border:1px solid #eee}figcaption{color:#555;font-size:.9rem}
figure.small{display:inline-block;vertical-align:top;width:calc(50% - 1rem);margin:1rem .5rem 1rem 0}
nav ul{columns:2}a{color:#0b5cad}
"""


def to_html(blocks: Sequence[Block], title: str) -> str:
    esc = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for b in blocks:
        if isinstance(b, Heading):
            parts.append(f'<h{b.level} id="{esc(b.anchor)}">{esc(b.text)}</h{b.level}>')
        elif isinstance(b, Contents):
            items = "".join(f'<li><a href="#{esc(h.anchor)}">{esc(h.text)}</a></li>' for h in _contents(blocks, b.level))
            parts.append(f"<nav><ul>{items}</ul></nav>")
        elif isinstance(b, Bullets):
            parts.append("<ul>" + "".join(f"<li>{_inline(item)}</li>" for item in b.items) + "</ul>")
        elif isinstance(b, Paragraph):
            parts.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Table):
            parts.append('<div class="wide"><table><thead><tr>' + "".join(f"<th>{_inline(h)}</th>" for h in b.header)
                         + "</tr></thead><tbody>")
            parts.extend("<tr>" + "".join(f'<td class="flag">{_inline(c)}</td>' if FLAG in c else f"<td>{_inline(c)}</td>"
                                          for c in r) + "</tr>" for r in b.rows)
            parts.append("</tbody></table></div>")
        elif isinstance(b, Image):
            data = base64.b64encode(b.path.read_bytes()).decode("ascii")
            parts.append(
                f'<figure{" class=small" if b.small else ""}><img alt="{esc(b.alt or b.caption)}" '
                f'src="data:image/png;base64,{data}">'
                f"<figcaption>{_inline(b.caption)}</figcaption></figure>"
            )
        elif isinstance(b, Code):
            parts.append(f"<pre><code>{esc(b.text)}</code></pre>")
    parts.append("</body></html>")
    return "\n".join(parts)


_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_STRONG = re.compile(r"\*\*(.+?)\*\*")
_EM = re.compile(r"(?<![\w*])\*(?!\s)([^*]+?)(?<!\s)\*(?![\w*])")


def _inline(text: str) -> str:
    """Escape, then render the inline Markdown the report uses: `code`, [text](href), **bold**, *em*."""
    chunks = html.escape(text, quote=False).split("`")
    return "".join(f"<code>{c}</code>" if i % 2 else _spans(c) for i, c in enumerate(chunks))


def _spans(text: str) -> str:
    text = _LINK.sub(lambda m: f'<a href="{html.escape(m.group(2))}">{m.group(1)}</a>', text)
    text = _STRONG.sub(r"<strong>\1</strong>", text)
    return _EM.sub(r"<em>\1</em>", text)


def write_png(path: Path, rgb: Any) -> Path:
    """An (H, W, 3) uint8 array as a PNG (zlib, no plotting library; the same bytes every time)."""
    import numpy as np

    arr = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = arr.shape[:2]
    raw = b"".join(b"\x00" + arr[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))
    path.write_bytes(png)
    return path


__all__ = ["FLAG", "Block", "Bullets", "Code", "Contents", "Heading", "Image", "Paragraph", "Table", "slug", "to_html",
           "to_markdown", "write_png"]
