"""examples/tutorial.ipynb: committed clean, as examples/make_tutorial.py writes it, and it runs end to end.

The executed notebook is checked against what its runs wrote (trials.jsonl, read here line by line),
not against numbers of its own: the tables it prints, the seed its video shows and the video itself.
"""

import base64
import json
import os
import re
import runpy
import sys

import nbformat
import numpy as np
import pytest
from conftest import REPO

NOTEBOOK = REPO / "examples" / "tutorial.ipynb"
SCRIPT = REPO / "examples" / "make_tutorial.py"
METHODS = ["ruf", "fruf", "ovruf", "predict"]
SEEDS = list(range(20))
FPS, PANEL_W, PANEL_H = 30, 400, 320  # the render cell's


def _code(nb) -> list[str]:
    return [cell.source for cell in nb.cells if cell.cell_type == "code"]


def test_the_committed_notebook_is_what_the_script_writes_and_has_no_outputs():
    committed = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(committed)
    assert committed == runpy.run_path(str(SCRIPT))["build"](), "run python examples/make_tutorial.py"
    for cell in committed.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.id


def test_mujoco_gl_is_set_before_anything_can_import_mujoco():
    code = _code(nbformat.read(NOTEBOOK, as_version=4))
    assert 'os.environ["MUJOCO_GL"] = "egl"' in code[0]
    assert not re.search(r"^\s*(import|from)\s+(?!os\b)", code[0], re.M), code[0]


# --- executed ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook run by nbclient in a fresh directory, on a kernel of this interpreter."""
    from nbclient import NotebookClient

    work = tmp_path_factory.mktemp("tutorial")
    # A kernelspec of our own, so that a user's "python3" kernel of another interpreter is not the one run
    spec = work / "jupyter" / "kernels" / "ovruf-tutorial"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "ovruf tutorial", "language": "python"}))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(work / "jupyter"))
        mp.setenv("MUJOCO_GL", "osmesa")  # the notebook's first cell must set egl itself
        NotebookClient(nb, timeout=600, kernel_name="ovruf-tutorial",
                       resources={"metadata": {"path": str(work)}}).execute()
    return nb, work / "results" / "tutorial"


def _outputs(nb):
    return [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]


def _stdout(nb) -> list[str]:
    return [out.text for out in _outputs(nb) if out.output_type == "stream" and out.name == "stdout"]


def _records(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _tables(nb) -> list[dict[str, tuple[int, int, int]]]:
    """Every summary table printed: method -> (successes, trials, collisions)."""
    tables = []
    for text in _stdout(nb):
        if text.startswith("method "):
            rows = {}
            for line in text.splitlines()[1:]:
                m = re.match(r"(\S+)\s+(\d+)/(\d+)\s+\[\d+, \d+\] %\s+(\d+)\s+\d+\s+\d+\s+"
                             r"(?:-|\d+\.\d\d s)$", line)
                assert m, line
                rows[m[1]] = (int(m[2]), int(m[3]), int(m[4]))
            tables.append(rows)
    return tables


def _counts(records) -> dict[str, tuple[int, int, int]]:
    return {method: (sum(r["outcome"] == "success" for r in records if r["method"] == method),
                     sum(r["method"] == method for r in records),
                     sum(r["outcome"] == "collision" for r in records if r["method"] == method))
            for method in METHODS}


@pytest.mark.slow
def test_the_notebook_runs_without_an_error(executed):
    nb, _ = executed
    outputs = _outputs(nb)
    assert outputs and not [out for out in outputs if out.output_type == "error"]
    stderr = "".join(out.text for out in outputs if out.output_type == "stream" and out.name == "stderr")
    assert "Traceback" not in stderr and "error" not in stderr.lower(), stderr


@pytest.mark.slow
def test_both_summary_tables_count_what_the_runs_recorded(executed):
    nb, out = executed
    scripted, pursue = _records(out / "scripted" / "trials.jsonl"), _records(out / "pursue" / "trials.jsonl")
    for records, behavior in ((scripted, "scripted"), (pursue, "pursue")):
        assert {r["opponent_behavior"] for r in records} == {behavior}
        assert sorted((r["method"], r["seed"]) for r in records) == sorted(
            (m, s) for m in METHODS for s in SEEDS)
    tables = _tables(nb)
    assert tables == [_counts(scripted), _counts(pursue)]
    assert {r["params"]["horizon"] for r in scripted if r["method"] == "predict"} == {0.5}  # the plugin ran
    # the text after the video says so of these seeds
    assert tables[0]["predict"][2] > tables[0]["ovruf"][2]
    lines = [line for text in _stdout(nb) for line in text.splitlines() if " scripted, " in line]
    assert lines == [f"{m:8} success {tables[0][m][0]:2} of 20 scripted, {tables[1][m][0]:2} pursued"
                     for m in METHODS]


@pytest.mark.slow
def test_the_paired_tests_name_every_pair_with_its_discordant_seeds(executed):
    nb, out = executed
    ok = {(r["method"], r["seed"]): r["outcome"] == "success"
          for r in _records(out / "scripted" / "trials.jsonl")}
    text = next(t for t in _stdout(nb) if " vs " in t)
    found = re.findall(r"(\S+) vs (\S+)\s+only \S+:\s+(\d+)\s+only \S+:\s+(\d+)\s+p = (\S+)", text)
    pairs = [(a, b) for i, a in enumerate(METHODS) for b in METHODS[i + 1:]]
    assert [(a, b) for a, b, *_ in found] == pairs
    for a, b, a_only, b_only, p in found:
        assert int(a_only) == sum(ok[a, s] and not ok[b, s] for s in SEEDS)
        assert int(b_only) == sum(ok[b, s] and not ok[a, s] for s in SEEDS)
        assert 0 < float(p) <= 1


@pytest.mark.slow
def test_the_field_plot_is_shown_inline(executed):
    import imageio.v3 as iio

    nb, _ = executed
    pngs = [out.data["image/png"] for out in _outputs(nb) if "image/png" in out.get("data", {})]
    assert len(pngs) == 1
    image = iio.imread(base64.b64decode(pngs[0]))
    h, w = image.shape[:2]
    assert w > 1.5 * h > 300  # two panels side by side
    assert image[..., :3].std() > 10  # not one colour


@pytest.mark.slow
def test_the_video_is_embedded_and_shows_the_first_seed_where_ovruf_and_predict_differ(executed, tmp_path):
    import imageio

    nb, out = executed
    records = _records(out / "scripted" / "trials.jsonl")
    by = {(r["method"], r["seed"]): r for r in records}
    differ = [s for s in SEEDS if by["ovruf", s]["outcome"] != by["predict", s]["outcome"]]
    assert differ, "no seed tells ovruf and predict apart: the video cell would show seed 0"
    seed = differ[0]
    assert (f"seed {seed}: ovruf {by['ovruf', seed]['outcome']}, predict {by['predict', seed]['outcome']}\n"
            in _stdout(nb))
    html = [o.data["text/html"] for o in _outputs(nb) if "<video" in o.get("data", {}).get("text/html", "")]
    assert len(html) == 1
    m = re.search(r'src="data:video/mp4;base64,([A-Za-z0-9+/=\s]+)"', html[0])
    assert m, html[0][:200]
    mp4 = tmp_path / "embedded.mp4"
    mp4.write_bytes(base64.b64decode(m[1]))
    n, first, moved = 0, None, 0
    for frame in imageio.get_reader(mp4):  # one frame at a time: the whole clip is some 170 MB
        assert frame.shape == (PANEL_H, 2 * PANEL_W, 3)
        first = frame.astype(int) if first is None else first
        moved = max(moved, int(np.abs(frame - first).max()))
        n += 1
    # until the later trial ends, plus a second held: from the records' own end times
    end = max(by["ovruf", seed]["sim_time"], by["predict", seed]["sim_time"])
    assert abs(n - (end + 1) * FPS) <= 1
    assert moved > 100  # the robots move
    assert os.path.getsize(out / f"seed{seed}.mp4") == mp4.stat().st_size
