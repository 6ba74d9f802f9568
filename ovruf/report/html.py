"""report.html: a run directory at a glance, in one self-contained file.

The page holds summary.md (every table, the paper's claims and their verdicts where `ovruf reproduce`
wrote them), every PNG plot of the directory, a gallery of clips where the caller gives one, and the
run's provenance from run.json. Images and clips are base64 data URIs and the style sheet is inline:
the file opens anywhere, offline, and can be mailed on its own. No JavaScript at all.

summary.md is converted, not rebuilt: its tables come from many writers (the summary, the paper's
tables and claims, the reactive and perception sections, a sweep's), and the Markdown they write is
the one form they all share. The converter knows the Markdown those writers use (headings,
paragraphs, lists, tables with escaped pipes, code, bold, images, links) and escapes everything else.
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ovruf.errors import UserError
from ovruf.util.atomic import write_text

PAGE = "report.html"
GALLERY = 4  # clips in a page's gallery by default (--gallery N): a few seconds of rendering each

# claims.py's verdict words (the paper layer is above this one): a verdict cell gets its colour
_VERDICTS = {"supported": "supported", "not supported": "open", "contradicted": "contradicted"}

_STYLE = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0; color: #1d2126;
       background: #f6f7f9; }
main { max-width: 1180px; margin: 0 auto; padding: 16px 24px 48px; background: #fff; }
header.run { border-bottom: 3px solid #2f6db5; margin-bottom: 12px; }
nav a { margin-right: 14px; }
h1 { font-size: 1.7em; } h2 { font-size: 1.35em; border-bottom: 1px solid #d8dde3; }
h3 { font-size: 1.15em; } h4 { font-size: 1.05em; }
code { font: 0.9em ui-monospace, "DejaVu Sans Mono", monospace; background: #eef1f4; padding: 0 3px; }
.table { overflow-x: auto; margin: 10px 0 16px; }
table { border-collapse: collapse; font-size: 0.88em; }
th, td { border: 1px solid #c9d0d8; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #e6ecf3; }
tr:nth-child(even) td { background: #f7f9fb; }
td.supported { background: #d9f2dd !important; } td.contradicted { background: #f9d9d6 !important; }
td.open { background: #f1f1f1 !important; }
figure { margin: 14px 0; } figure img { max-width: 100%; height: auto; border: 1px solid #d8dde3; }
figcaption { font-size: 0.85em; color: #4a525c; }
.gallery { display: flex; flex-wrap: wrap; gap: 16px; }
.gallery figure { margin: 0; flex: 0 1 auto; }
.gallery video { display: block; max-width: 100%; border: 1px solid #9aa5b1; background: #000; }
.note { color: #4a525c; font-style: italic; }
dl.provenance { display: grid; grid-template-columns: max-content 1fr; gap: 2px 14px; }
dl.provenance dt { font-weight: 600; } dl.provenance dd { margin: 0; overflow-wrap: anywhere; }
"""


@dataclass(frozen=True)
class Clip:
    """One clip of the gallery: an H.264 MP4 and its poster (a PNG of its last frame), as bytes.

    title: what it shows ("protocol:7, seed 7: ovruf vs ruf"); caption: how each trial ended;
    alt: the clip in words, for the video's aria-label and the poster's alt text."""

    title: str
    caption: str
    alt: str
    mp4: bytes
    poster: bytes


def check_gallery(value, where: str = "gallery") -> int:
    """A number of clips: an int >= 0 (0 turns the gallery off); UserError naming `where` else."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise UserError(f"{where}: expected a number of clips >= 0 (0 turns the gallery off), got {value!r}")
    return value


def data_uri(payload: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(payload).decode('ascii')}"


# ---------------------------------------------------------------------------------------------------
# Markdown, as the reports write it

_CODE = re.compile(r"`([^`]+)`")
_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_BOLD = re.compile(r"\*\*(.+?)\*\*")
_ITALIC = re.compile(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])")
_PIPE = re.compile(r"(?<!\\)\|")
_HEADING = re.compile(r"(#{1,6})\s+(.*)")
_RULE = re.compile(r"\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?")
_ITEM = re.compile(r"(?:[-*]|\d+\.)\s+(.*)")


def _inline(text: str) -> str:
    """One line's inline Markdown as HTML: code spans first (nothing inside them is Markdown), then
    links, bold and italic, on text escaped as it goes. A link to another site stays text: the page
    reaches for nothing outside itself."""
    parts = _CODE.split(text)
    out = []
    for i, part in enumerate(parts):
        if i % 2:  # in a table cell, code's own pipes are escaped too (GitHub reads them so)
            out.append(f"<code>{html.escape(part.replace(chr(92) + '|', '|'), quote=False)}</code>")
            continue
        s = html.escape(part.replace("\\|", "|"), quote=False)

        def link(m: re.Match) -> str:
            label, href = m.group(1), html.unescape(m.group(2))
            if re.match(r"[a-z][a-z0-9+.-]*:", href, re.I):
                return f"{label} ({html.escape(href, quote=False)})"
            return f'<a href="{html.escape(href)}">{label}</a>'

        s = _LINK.sub(link, s)
        s = _BOLD.sub(r"<strong>\1</strong>", s)
        s = _ITALIC.sub(r"<em>\1</em>", s)
        out.append(s)
    return "".join(out)


def split_row(line: str) -> list[str]:
    """A Markdown table row's cells, as written: split at every pipe that is not escaped (the
    reports' cell() escapes a label's own, in code too), the outer pipes dropped."""
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    return [c.strip() for c in _PIPE.split(s)]


def _cell(tag: str, text: str) -> str:
    plain = re.sub(r"[*`]", "", text).strip().lower()
    verdict = _VERDICTS.get(plain)
    cls = f' class="{verdict}"' if verdict and tag == "td" else ""
    return f"<{tag}{cls}>{_inline(text)}</{tag}>"


def _table(lines: list[str]) -> str:
    head = split_row(lines[0])
    rows = [split_row(line) for line in lines[2:]]
    out = ['<div class="table"><table>', "<thead><tr>" + "".join(_cell("th", c) for c in head)
           + "</tr></thead>", "<tbody>"]
    for row in rows:
        row = (row + [""] * len(head))[:max(len(head), len(row))]  # a short row gets empty cells
        out.append("<tr>" + "".join(_cell("td", c) for c in row) + "</tr>")
    out += ["</tbody></table></div>"]
    return "\n".join(out)


def _figure(alt: str, src: str, images) -> str:
    """An image of the Markdown, embedded from the run directory (images(src) -> data URI or None)."""
    uri = images(src)
    alt = alt.strip() or Path(src).stem.replace("_", " ")
    if uri is None:
        return f'<p class="note">{html.escape(src)} was not written ({html.escape(alt)}).</p>'
    return (f'<figure><img src="{uri}" alt="{html.escape(alt)}"><figcaption>{html.escape(alt)} '
            f"({html.escape(Path(src).name)})</figcaption></figure>")


def markdown_html(text: str, images=lambda src: None, heading_ids: dict | None = None) -> str:
    """The reports' Markdown as HTML. images(src) -> a data URI for an image's file, or None (the
    page then says it was not written). heading_ids, when given, collects {id: heading text} of the
    level-2 headings, for the page's navigation."""
    lines = text.splitlines()
    out: list[str] = []
    para: list[str] = []
    items: list[str] = []
    used: set[str] = set()

    def flush() -> None:
        if para:
            out.append("<p>" + " ".join(_inline(x) for x in para) + "</p>")
            para.clear()
        if items:
            out.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in items) + "</ul>")
            items.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        stripped = line.strip()
        if not stripped:
            flush()
            i += 1
            continue
        if stripped.startswith("|") and i + 1 < len(lines) and _RULE.fullmatch(lines[i + 1].strip()):
            flush()
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                j += 1
            out.append(_table([x.strip() for x in lines[i:j]]))
            i = j
            continue
        heading = _HEADING.fullmatch(stripped)
        image = _IMAGE.fullmatch(stripped)
        item = _ITEM.fullmatch(stripped)
        if heading:
            flush()
            level, words = len(heading.group(1)), heading.group(2)
            slug = re.sub(r"[^a-z0-9]+", "-", re.sub(r"`", "", words).lower()).strip("-") or "section"
            base, n = slug, 2
            while slug in used:
                slug, n = f"{base}-{n}", n + 1
            used.add(slug)
            if heading_ids is not None and level == 2:
                heading_ids[slug] = re.sub(r"[`*]", "", words)
            out.append(f'<h{level} id="{slug}">{_inline(words)}</h{level}>')
        elif image:
            flush()
            out.append(_figure(image.group(1), image.group(2), images))
        elif item:
            if para:
                flush()
            items.append(item.group(1))
        elif items and line.startswith((" ", "\t")):
            items[-1] += " " + stripped  # an item's continued line
        else:
            if items:
                flush()
            para.append(stripped)
        i += 1
    flush()
    return "\n".join(out)


def markdown_images(text: str) -> list[str]:
    """The image files a Markdown text shows, in order."""
    return [m.group(2) for m in _IMAGE.finditer(text)]


# ---------------------------------------------------------------------------------------------------
# The page


def _png(out_dir: Path):
    """images(src) for markdown_html: a PNG inside the run directory as a data URI, or None."""
    root = out_dir.resolve()

    def images(src: str) -> str | None:
        path = (out_dir / src).resolve()
        if root not in path.parents or path.suffix.lower() != ".png" or not path.is_file():
            return None
        return data_uri(path.read_bytes(), "image/png")

    return images


def _provenance(out_dir: Path) -> str:
    """run.json's what-and-where, as a definition list per run that wrote into the directory."""
    path = out_dir / "run.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return f'<p class="note">No readable {html.escape(path.name)} in this directory.</p>'
    if not isinstance(manifest, dict):
        return f'<p class="note">{html.escape(path.name)} is not a run manifest.</p>'
    setup = [(key, manifest.get(key)) for key in ("command", "method", "opponents", "opponent_motion",
                                                  "opponent_behavior", "scenario", "robot", "timestep",
                                                  "robot_sha256")
             if manifest.get(key) is not None]
    perception = manifest.get("perception")
    if isinstance(perception, dict):
        setup.append(("perception", perception.get("label") or perception.get("name")))
    elif perception is not None:
        setup.append(("perception", perception))
    table = manifest.get("methods") or manifest.get("configurations")
    if isinstance(table, dict):
        setup.append(("methods" if "methods" in manifest else "configurations", "; ".join(map(str, table))))
    parts = ["<h3>The experiment</h3>", _dl(setup)]
    runs = manifest.get("provenance") if isinstance(manifest.get("provenance"), list) else []
    for n, p in enumerate(runs, 1):
        if not isinstance(p, dict):
            continue
        commit = p.get("git_commit")
        if commit and p.get("git_dirty"):
            commit += " (with uncommitted changes)"
        seeds = p.get("seeds")
        if isinstance(seeds, dict) and "start" in seeds:
            seeds = f"{seeds['start']}..{seeds['start'] + seeds['count'] - 1} ({seeds['count']})"
        elif isinstance(seeds, dict):
            seeds = ", ".join(map(str, seeds.get("list", [])))
        rows = [("command line", p.get("command_line")), ("ovruf", p.get("ovruf_version")),
                ("MuJoCo", p.get("mujoco_version")), ("Python", p.get("python_version")),
                ("machine", f"{p.get('platform')}, {p.get('cpu_count')} CPUs"),
                ("git commit", commit or "none (not run from a git checkout)"),
                ("seeds", seeds if seeds is not None else "none (a fixed scene's repeats)"),
                ("trials asked for", p.get("trials"))]
        title = "The run" if len(runs) == 1 else f"Run {n} of {len(runs)} into this directory"
        parts += [f"<h3>{title}</h3>", _dl(rows)]
    return "\n".join(parts)


def _dl(rows) -> str:
    body = "".join(f"<dt>{html.escape(str(k))}</dt><dd><code>{html.escape(str(v))}</code></dd>"
                   for k, v in rows)
    return f'<dl class="provenance">{body}</dl>'


def _gallery(clips: Sequence[Clip] | None, note: str | None) -> str:
    parts = []
    if note:
        parts.append(f'<p class="note">{html.escape(note)}</p>')
    if clips:
        parts.append('<div class="gallery">')
        for clip in clips:
            alt = html.escape(clip.alt)
            parts.append(
                f'<figure><video controls muted loop autoplay playsinline preload="auto" '
                f'aria-label="{alt}" poster="{data_uri(clip.poster, "image/png")}">'
                f'<source src="{data_uri(clip.mp4, "video/mp4")}" type="video/mp4"></video>'
                f"<figcaption><strong>{html.escape(clip.title)}</strong><br>{html.escape(clip.caption)}"
                "</figcaption></figure>")
        parts.append("</div>")
    return "\n".join(parts)


def write_page(out_dir: str | Path, clips: Sequence[Clip] | None = None, gallery_note: str | None = None,
               links: Sequence[tuple[str, str]] = (), gallery_intro: str = "") -> Path:
    """Write DIR/report.html from DIR/summary.md, DIR/*.png and DIR/run.json, with a gallery where
    `clips` or `gallery_note` is given (None and None: the page has no gallery section). links:
    (words, relative href) of the pages of related runs (reproduce's sub-directories). Returns the
    page's path."""
    out_dir = Path(out_dir)
    summary = out_dir / "summary.md"
    try:
        text = summary.read_text(encoding="utf-8")
    except OSError:
        text = "# Run\n\nNo summary.md in this directory.\n"
    lines = text.splitlines()
    title = lines[0][2:].strip() if lines and lines[0].startswith("# ") else "Run"
    body_md = "\n".join(lines[1:]) if lines and lines[0].startswith("# ") else text
    sections: dict[str, str] = {}
    images = _png(out_dir)
    summary_html = markdown_html(body_md, images, sections)
    # every plot of the directory: those summary.md does not show, after it, by name
    shown = {Path(src).name for src in markdown_images(text)}
    more = [p for p in sorted(out_dir.glob("*.png")) if p.name not in shown]
    nav = [(slug, words) for slug, words in sections.items()]
    extra = []
    if more:
        extra.append('<h2 id="more-plots">More plots</h2>')
        extra += [_figure(p.stem.replace("_", " "), p.name, images) for p in more]
        nav.append(("more-plots", "More plots"))
    if clips is not None or gallery_note is not None:
        intro = f"<p>{html.escape(gallery_intro)}</p>" if gallery_intro else ""
        extra += ['<h2 id="gallery">Gallery</h2>', intro, _gallery(clips, gallery_note)]
        nav.append(("gallery", "Gallery"))
    if links:
        extra.append('<h2 id="related">Related runs</h2><ul>' + "".join(
            f'<li><a href="{html.escape(href)}">{html.escape(words)}</a></li>' for words, href in links)
            + "</ul>")
        nav.append(("related", "Related runs"))
    extra += ['<h2 id="provenance">Provenance</h2>', _provenance(out_dir)]
    nav.append(("provenance", "Provenance"))
    page = "\n".join([
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}: {html.escape(out_dir.name)}</title>",
        f"<style>{_STYLE}</style>", "</head>", "<body><main>",
        f'<header class="run"><h1>{_inline(title)}</h1><p>Run directory <code>{html.escape(out_dir.name)}'
        "</code>: its summary.md, plots and run.json in one page.</p>",
        "<nav>" + "".join(f'<a href="#{s}">{html.escape(w)}</a>' for s, w in nav) + "</nav></header>",
        summary_html, *extra, "</main></body>", "</html>", ""])
    path = out_dir / PAGE
    write_text(path, page, "report page")
    return path
