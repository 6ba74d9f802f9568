"""report.html: the Markdown converter against hand-written tables, the gallery's choice of seeds
against hand-made records, and real run directories' pages opened in headless Chromium (Debian's
`chromium`; those tests skip where it is not installed)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import base64  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
from html.parser import HTMLParser  # noqa: E402
from pathlib import Path  # noqa: E402

import chromium  # noqa: E402  (tests/chromium.py: pytest puts tests/ on sys.path)
import imageio.v3 as iio  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ovruf.cli import main  # noqa: E402
from ovruf.engine.rundir import read_records  # noqa: E402
from ovruf.report.html import markdown_html, split_row, write_page  # noqa: E402
from ovruf.video.gallery import gallery, telling_pairs, write_run_page  # noqa: E402

needs_chromium = pytest.mark.skipif(chromium.chromium() is None,
                                    reason="no chromium here (Debian: apt-get install -y chromium)")


# --------------------------------------------------------------------------------------------------
# An independent reading of the page and of summary.md


class _Page(HTMLParser):
    """The page's tables (header cells, body rows as cell texts), images, videos and any URL."""

    def __init__(self):
        super().__init__()
        self.tables: list[dict] = []
        self.images: list[dict] = []
        self.videos: list[dict] = []
        self.sources: list[str] = []
        self.hrefs: list[str] = []
        self.scripts = 0
        self._cell: list[str] | None = None
        self._row: list[str] | None = None
        self._section = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append({"head": [], "rows": []})
        elif tag in ("thead", "tbody"):
            self._section = tag
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(a)
        elif tag == "video":
            self.videos.append(a)
        elif tag == "source":
            self.sources.append(a.get("src", ""))
        elif tag == "a":
            self.hrefs.append(a.get("href", ""))
        elif tag == "script":
            self.scripts += 1

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            table = self.tables[-1]
            (table["head"].extend if self._section == "thead" else table["rows"].append)(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(page: Path) -> _Page:
    p = _Page()
    p.feed(page.read_text(encoding="utf-8"))
    return p


def md_tables(text: str) -> list[dict]:
    """Every table of a Markdown text: runs of lines starting with "|" whose second line is the
    rule; cells as plain text (code ticks and bold marks dropped, escaped pipes as pipes)."""
    def plain(cell: str) -> str:
        return re.sub(r"\*\*|`", "", cell.strip()).replace("\\|", "|")

    def cells(line: str) -> list[str]:
        return [plain(c) for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]

    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            j = i + 2
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.append({"head": cells(lines[i]), "rows": [cells(x) for x in lines[i + 2:j]]})
            i = j
        else:
            i += 1
    return out


def data_payload(uri: str, mime: str) -> bytes:
    prefix = f"data:{mime};base64,"
    assert uri.startswith(prefix), uri[:40]
    return base64.b64decode(uri[len(prefix):])


def check_static(out: Path) -> _Page:
    """What report.html must hold, read without a browser: summary.md's every table, cell for cell;
    every PNG of the directory, byte for byte; alt text on every image; nothing from outside."""
    page = parse(out / "report.html")
    want = md_tables((out / "summary.md").read_text(encoding="utf-8"))
    assert want, "summary.md has tables"
    assert [t["head"] for t in page.tables] == [t["head"] for t in want]
    assert [t["rows"] for t in page.tables] == [t["rows"] for t in want]
    assert all((img.get("alt") or "").strip() for img in page.images), page.images
    embedded = [data_payload(img["src"], "image/png") for img in page.images]
    for png in sorted(out.glob("*.png")):
        assert png.read_bytes() in embedded, f"{png.name} is not on the page"
    assert page.scripts == 0
    text = (out / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", text), "the page reaches outside itself"
    return page


# --------------------------------------------------------------------------------------------------
# The converter


def test_a_table_cell_keeps_an_escaped_pipe_and_its_code():
    assert split_row(r"| `a\|b` | 2 |") == [r"`a\|b`", "2"]
    html = markdown_html("| method | p |\n|---|---|\n| `ovruf:x\\|y` | 0.05 |\n| **supported** | <1 |\n")
    assert "<th>method</th><th>p</th>" in html
    assert "<td><code>ovruf:x|y</code></td><td>0.05</td>" in html
    assert '<td class="supported"><strong>supported</strong></td><td>&lt;1</td>' in html


def test_headings_lists_paragraphs_and_links():
    ids = {}
    html = markdown_html("# A\n\n## The `x` claims\n\nOne line\nand the next.\n\n- first\n- second\n\n"
                         "## The `x` claims\n\nSee [files](files.md) and [the site](https://example.org).\n",
                         heading_ids=ids)
    assert '<h2 id="the-x-claims">The <code>x</code> claims</h2>' in html
    assert '<h2 id="the-x-claims-2">' in html  # a repeated heading gets an id of its own
    assert ids == {"the-x-claims": "The x claims", "the-x-claims-2": "The x claims"}
    assert "<p>One line and the next.</p>" in html
    assert "<ul><li>first</li><li>second</li></ul>" in html
    assert '<a href="files.md">files</a>' in html
    assert "https://example.org" in html and 'href="https' not in html


def test_an_image_is_embedded_or_said_to_be_missing():
    html = markdown_html("![success rates](success.png)\n\n![](gone.png)\n",
                         images=lambda src: "data:image/png;base64,AAAA" if src == "success.png" else None)
    assert '<img src="data:image/png;base64,AAAA" alt="success rates">' in html
    assert "gone.png was not written (gone)" in html


def _png(path: Path, rgb) -> None:
    iio.imwrite(path, np.full((40, 60, 3), rgb, np.uint8))


def test_a_page_holds_every_table_every_plot_and_the_provenance(tmp_path):
    (tmp_path / "summary.md").write_text(
        "# Trials (hand-made)\n\nIntro with `code`.\n\n| method | success |\n|---|---|\n| ruf | 50 % |\n"
        "| `ovruf:w=1\\|2` | 75 % |\n\n## Claims\n\n| claim | verdict |\n|---|---|\n"
        "| faster | **contradicted** |\n\n![success rates](success.png)\n", encoding="utf-8")
    _png(tmp_path / "success.png", (200, 30, 30))
    _png(tmp_path / "extra_plot.png", (30, 200, 30))  # a plot summary.md does not show
    (tmp_path / "run.json").write_text(json.dumps({
        "command": "trials", "opponents": 3, "methods": {"ruf": {}, "ovruf": {}},
        "provenance": [{"ovruf_version": "9.9.9", "mujoco_version": "4.2.0", "python_version": "3.11.7",
                        "platform": "Linux-test", "cpu_count": 2, "git_commit": "abc123", "git_dirty": True,
                        "seeds": {"start": 5, "count": 3}, "trials": 6,
                        "command_line": "ovruf trials --seed 5 --trials 3"}]}), encoding="utf-8")
    page_path = write_page(tmp_path)
    page = check_static(tmp_path)
    assert page.tables[0]["rows"] == [["ruf", "50 %"], ["ovruf:w=1|2", "75 %"]]
    text = page_path.read_text(encoding="utf-8")
    assert '<td class="contradicted">' in text
    assert [img["alt"] for img in page.images] == ["success rates", "extra plot"]
    for words in ("9.9.9", "4.2.0", "Linux-test, 2 CPUs", "abc123 (with uncommitted changes)", "5..7 (3)",
                  "ovruf trials --seed 5 --trials 3", "ruf; ovruf"):
        assert words in text, words
    assert "<title>Trials (hand-made): " in text
    assert 'id="gallery"' not in text  # no gallery asked for: no section


# --------------------------------------------------------------------------------------------------
# Which seeds the gallery shows


def _rec(method, seed, outcome):
    return {"method": method, "name": method.split(":")[0], "seed": seed, "outcome": outcome}


def test_telling_pairs_differ_in_outcome_and_vary_seed_and_method():
    records = [
        _rec("ovruf", 0, "success"), _rec("ruf", 0, "collision"), _rec("apf", 0, "timeout"),
        _rec("ovruf", 1, "collision"), _rec("ruf", 1, "collision"), _rec("apf", 1, "success"),
        _rec("ovruf", 2, "success"), _rec("ruf", 2, "success"), _rec("apf", 2, "success"),
    ]
    # by hand: differing pairs are (0, ruf), (0, apf), (1, apf); seed 2 ties everywhere. The first
    # pick is seed 0 against ruf (the run's order); then seed 1, unseen, against apf; then (0, apf)
    pairs = telling_pairs(records, 10, order=["ovruf", "ruf", "apf"])
    assert [(a["seed"], b["method"]) for a, b in pairs] == [(0, "ruf"), (1, "apf"), (0, "apf")]
    assert all(a["method"] == "ovruf" and a["outcome"] != b["outcome"] for a, b in pairs)
    assert telling_pairs(records, 2, order=["ovruf", "ruf", "apf"]) == pairs[:2]
    assert telling_pairs(records, 0) == []


def test_a_success_against_a_failure_comes_before_two_failures():
    records = [_rec("ovruf", 0, "collision"), _rec("ruf", 0, "timeout"), _rec("apf", 0, "success")]
    pairs = telling_pairs(records, 1, order=["ovruf", "ruf", "apf"])
    assert [(a["seed"], b["method"]) for a, b in pairs] == [(0, "apf")]


def test_a_labelled_ovruf_is_the_reference_where_plain_ovruf_did_not_run():
    records = [_rec("ruf", 3, "success"), _rec("ovruf:weights=1/1/1/1", 3, "wall")]
    [(mine, other)] = telling_pairs(records, 4)
    assert (mine["method"], other["method"]) == ("ovruf:weights=1/1/1/1", "ruf")


def test_the_gallery_says_why_it_is_empty(tmp_path):
    no_logs = [_rec("ovruf", 0, "success"), _rec("ruf", 0, "collision")]
    assert gallery(no_logs, tmp_path)[0] == []
    assert "--no-logs" in gallery(no_logs, tmp_path)[1]
    logged = [{**r, "log": f"logs/{r['method']}_0.npz"} for r in no_logs]
    clips, note = gallery(logged, tmp_path)
    assert clips == [] and "seed 0 (ruf: a log is missing)" in note
    alike = [{**r, "outcome": "success"} for r in logged]
    assert "no seed tells them apart" in gallery(alike, tmp_path)[1]
    without = [{**r, "method": "ruf", "name": "ruf"} for r in logged[:1]]
    assert "OV-RUF did not run here" in gallery(without, tmp_path)[1]


def test_a_negative_clip_count_is_refused_in_one_line(tmp_path, capsys):
    code = main(["trials", "--methods", "ovruf", "--trials", "1", "--gallery", "-1",
                 "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == ["ovruf trials: error: --gallery: expected a number of clips >= 0 "
                                 "(0 turns the gallery off), got -1"]
    assert not (tmp_path / "x").exists()  # refused before anything ran


# --------------------------------------------------------------------------------------------------
# A real run's page


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """`ovruf trials` on seed 2, where OV-RUF collides and APF reaches the target (its records say
    so, checked below): one clip."""
    out = tmp_path_factory.mktemp("report") / "run"
    code = main(["trials", "--methods", "ovruf,apf", "--trials", "1", "--seed", "2", "--out", str(out),
                 "--no-progress"])
    assert code == 0
    return out


def test_a_tiny_run_writes_every_table_plot_and_its_clip(tiny_run):
    records = read_records(tiny_run / "trials.jsonl")
    outcomes = {r["method"]: r["outcome"] for r in records}
    assert outcomes["ovruf"] != outcomes["apf"]  # the seed this test needs
    page = check_static(tiny_run)
    assert {p.name for p in tiny_run.glob("*.png")} >= {"success.png", "trajectories.png"}
    assert len(page.videos) == 1
    label = page.videos[0]["aria-label"]
    assert "protocol seed 2" in label and "ovruf" in label and "apf" in label
    mp4 = data_payload(page.sources[0], "video/mp4")
    assert mp4[4:8] == b"ftyp"
    frames = _ffmpeg_frames(mp4)
    n, h, w = frames.shape[:3]
    assert (w, h) == (640, 256)  # two panels of 320 x 256
    # a few seconds: the longer trial (APF's) plays in about 4 s at 15 fps, never slower than real time
    t_end = max(r["sim_time"] for r in records)
    assert 3.0 * 15 <= n <= min(6.0, t_end + 1.0) * 15
    poster = data_payload(page.videos[0]["poster"], "image/png")
    assert iio.imread(poster).shape[:2] == (256, 640)


def _ffmpeg_frames(mp4: bytes) -> np.ndarray:
    import tempfile

    import imageio.v2 as imageio

    with tempfile.NamedTemporaryFile(suffix=".mp4") as f:
        f.write(mp4)
        f.flush()
        with imageio.get_reader(f.name, format="FFMPEG") as reader:
            return np.stack([frame for frame in reader.iter_data()])


def test_the_gallery_can_be_turned_off(tiny_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_run, copy)
    write_run_page(read_records(copy / "trials.jsonl"), copy, 0)
    page = check_static(copy)
    assert page.videos == []
    assert "The gallery was turned off (--no-gallery)." in (copy / "report.html").read_text(encoding="utf-8")


def test_no_logs_leaves_a_note_not_a_gallery(tmp_path):
    out = tmp_path / "nologs"
    assert main(["trials", "--methods", "ovruf", "--trials", "1", "--seed", "2", "--no-logs",
                 "--out", str(out), "--no-progress"]) == 0
    page = check_static(out)
    assert page.videos == []
    assert "No trial logs were kept (--no-logs)" in (out / "report.html").read_text(encoding="utf-8")


# --------------------------------------------------------------------------------------------------
# In Chromium


def _region(shot: np.ndarray, box) -> np.ndarray:
    x, y, w, h = (int(round(v)) for v in box)
    return shot[y:y + h, x:x + w, :3].astype(float)


def check_in_chromium(out: Path, clips: int) -> chromium.Page:
    """The page loads with no error or warning; each table, image and video is where the DOM says,
    and the screenshot shows it there: an image's region is its PNG, a table's holds text, a video's
    holds a picture; the margin beside the page is plain, so that these checks can tell."""
    page = chromium.open_page(out / "report.html")
    assert page.errors == []
    facts = page.facts
    shot = iio.imread(page.screenshot)
    assert shot.shape[1] == page.width and shot.shape[0] >= facts["height"] - 1
    tables = md_tables((out / "summary.md").read_text(encoding="utf-8"))
    assert [t["head"] for t in facts["tables"]] == [t["head"] for t in tables]
    assert [t["rows"] for t in facts["tables"]] == [len(t["rows"]) for t in tables]
    margin = shot[:, :20, :3].astype(float)  # the body's plain background left of <main>
    assert np.ptp(margin, axis=(0, 1)).max() <= 2  # one colour, top to bottom
    for t in facts["tables"]:
        region = _region(shot, t["box"])
        assert region.size and (region.mean(axis=2) < 110).mean() > 0.01, t["head"]  # dark text drawn
    pngs = {png.name: iio.imread(png)[..., :3] for png in out.glob("*.png")}
    assert len(facts["images"]) == len(pngs)
    for img in facts["images"]:
        assert img["alt"].strip() and img["width"] > 0
        region = _region(shot, img["box"])
        # the PNG it shows, at its drawn size: inside the 1 px border, compared pixel for pixel
        # with the source sampled to that size
        source = next(p for p in pngs.values() if p.shape[1] == img["width"] and p.shape[0] == img["height"])
        inner = region[1:-1, 1:-1]
        rows = np.linspace(0, source.shape[0] - 1, inner.shape[0]).round().astype(int)
        cols = np.linspace(0, source.shape[1] - 1, inner.shape[1]).round().astype(int)
        assert np.abs(inner - source[rows][:, cols]).mean() < 12, img["alt"]
    assert len(facts["videos"]) == clips
    for v in facts["videos"]:
        assert v["error"] is None and v["ready"] >= 2 and (v["width"], v["height"]) == (640, 256), v
        assert 2.5 <= v["duration"] <= 6.5 and v["label"].startswith("Replay of ")
        region = _region(shot, v["box"])
        assert region.std() > 20  # a field, trails and text, not a blank box
    return page


@needs_chromium
def test_the_checks_in_chromium_can_fail(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><html><body><img src="missing.png" alt="">'
                   "<script>console.error('broken on purpose')</script></body></html>", encoding="utf-8")
    page = chromium.open_page(bad)
    assert any("broken on purpose" in e for e in page.errors)
    assert any("missing.png" in e or "ERR_FILE_NOT_FOUND" in e for e in page.errors), page.errors
    assert page.facts["scripts"] == 1 and page.facts["images"][0]["width"] == 0


@needs_chromium
def test_a_tiny_runs_page_in_chromium(tiny_run):
    check_in_chromium(tiny_run, clips=1)


# --------------------------------------------------------------------------------------------------
# `ovruf reproduce`


@pytest.mark.slow
@needs_chromium
def test_reproduce_page_shows_every_table_plot_and_four_clips(tmp_path):
    # seeds 2 and 3: on seed 2 OV-RUF collides where three others reach the target; pursuing
    # opponents part it from others on more
    out = tmp_path / "reproduce"
    assert main(["reproduce", "--trials", "2", "--seed", "2", "--gallery", "6", "--out", str(out),
                 "--no-progress"]) == 0
    # the gallery: the main run's telling seeds first, then the other directories' (pursue's here)
    pairs = telling_pairs(read_records(out / "trials.jsonl"), 6)
    more = telling_pairs(read_records(out / "pursue" / "trials.jsonl"), 6)
    assert len(pairs) + len(more) >= 4
    page = check_static(out)
    assert len(page.videos) >= 4
    text = (out / "report.html").read_text(encoding="utf-8")
    for a, b in pairs:
        assert f"<strong>protocol seed {a['seed']}: {a['method']} vs {b['method']}</strong>" in text
    assert ", pursue opponents: ovruf vs " in text
    # the claims and their verdicts, coloured
    assert "The paper&#x27;s claims" in text or "The paper's claims" in text
    assert re.search(r'<td class="(supported|open|contradicted)">', text)
    # every other directory's page, linked from this one, there and whole
    for sub in ("random", "pursue", "orca", "realistic"):
        assert f'href="{sub}/report.html"' in text
        check_static(out / sub)
    check_in_chromium(out, clips=len(page.videos))


# --------------------------------------------------------------------------------------------------
# `ovruf sweep` and the Python API


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    config = root / "tiny.toml"
    config.write_text('method = "ovruf"\nseeds = { start = 2, count = 1 }\n[grid]\nweights.1 = [1.0, 3.0]\n'
                      "R = [0.8]\n", encoding="utf-8")
    out = root / "out"
    assert main(["sweep", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    return out


def test_a_sweeps_page_has_its_table_and_heatmap_and_no_gallery(tiny_sweep):
    page = check_static(tiny_sweep)
    assert (tiny_sweep / "heatmap.png").exists() and len(page.images) == 1
    assert {row[1] for row in page.tables[0]["rows"]} == {"ovruf:weights=1/2/3/1,R=0.8",
                                                           "ovruf:weights=3/2/3/1,R=0.8"}
    text = (tiny_sweep / "report.html").read_text(encoding="utf-8")
    assert 'id="gallery"' not in text
    assert "<dt>method</dt><dd><code>ovruf</code></dd>" in text  # run.json's
    assert "<dt>configurations</dt><dd><code>ovruf:weights=1/2/3/1,R=0.8; ovruf:weights=3/2/3/1,R=0.8" in text


@pytest.mark.slow  # the trials page's check covers the same code; this one adds the heatmap
@needs_chromium
def test_a_sweeps_page_in_chromium(tiny_sweep):
    check_in_chromium(tiny_sweep, clips=0)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "6"])
def test_the_api_refuses_a_bad_gallery_before_running(tmp_path, bad):
    import ovruf

    with pytest.raises(ovruf.UserError, match=r"^gallery: expected a number of clips >= 0"):
        ovruf.run("ovruf", seeds=[0], out=tmp_path / "run", gallery=bad)
    assert not (tmp_path / "run").exists()
