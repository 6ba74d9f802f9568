"""Writes examples/tutorial.ipynb from the cells below, without outputs: `python examples/make_tutorial.py`.

The cells are kept here as plain text so that a change to the tutorial reads as a diff;
tests/test_notebook.py checks that the committed notebook is what this script writes, and executes it.
"""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

NOTEBOOK = Path(__file__).resolve().parent / "tutorial.ipynb"

CELLS = [
    ("md", """\
# OV-RUF in a notebook

A tour in one sitting, about a minute on two cores:

1. a navigation method of your own, registered here;
2. its trials beside the built-in RUF, FRUF and OV-RUF on the protocol's seeds, with the summary and
   the paired tests;
3. the heading field it gives, and a video of one trial, shown inline;
4. the same trials with opponents that chase the robot.

Files go to `results/tutorial/` under the directory the notebook runs in."""),
    ("md", """\
MuJoCo picks its OpenGL backend when it is first imported, so this comes first: EGL renders offscreen
with no display (Mesa's software EGL on a machine without a GPU)."""),
    ("code", """\
import os

os.environ["MUJOCO_GL"] = "egl\""""),
    ("code", """\
from dataclasses import dataclass, field
from pathlib import Path

from IPython.display import Image, Video, display

import ovruf
from ovruf.cli import main
from ovruf.navigation import OVRUFParams, answer_nearest, method_info, ov_ruf

OUT = Path("results/tutorial")
SEEDS = range(20)  # the protocol's seeds 0..19: each is one scene, the same for every method
print("ovruf", ovruf.__version__)"""),
    ("md", """\
## A method of your own

OV-RUF answers to where the nearest opponent is now. `predict` answers to where each opponent will be
`horizon` seconds from now if it keeps its velocity: OV-RUF's field around that point. A method is a
function of the observation `obs` (one row per running trial: `obs.H` the robot's position, `obs.T` the
target, `obs.O` and `obs.Vo` the opponents' positions and velocities, shape (m, K, 2)) returning the
heading F, the speed (None: the usual speed law), a case per row and, if it likes, the opponent each
row answered to. Its parameters are a frozen
dataclass: `predict:horizon=1` sets one, as a built-in's are set. It borrows OV-RUF's case names and
colours, so its videos and field plots read the same."""),
    ("code", """\
@dataclass(frozen=True)
class PredictParams:
    horizon: float = field(default=0.5, metadata={"unit": "s"})
    r: float = field(default=0.25, metadata={"unit": "m"})  # OV-RUF's rings, drawn in plots and videos
    R: float = field(default=0.8, metadata={"unit": "m"})

    def __post_init__(self):
        if not 0 <= self.horizon <= 5:
            raise ValueError(f"horizon: must be within 0..5 s, got {self.horizon}")


def predict(obs, params):
    ahead = obs.O + params.horizon * obs.Vo  # (m, K, 2): each opponent, horizon seconds on
    F, case, nearest = answer_nearest(ov_ruf, obs.H, obs.T, ahead, obs.Vo,
                                      OVRUFParams(r=params.r, R=params.R))
    return F, None, case, nearest  # nearest: the opponent answered to, whose rings the video draws


ov = method_info("ovruf")
info = ovruf.register_method("predict", predict, params=PredictParams, replace=True,
                              summary="OV-RUF around where the opponents will be in `horizon` s",
                              cases={number: (name, ov.case_rgb[number]) for number, name in ov.cases})
print(info.name, info.defaults())"""),
    ("md", """\
## Its trials beside the built-ins

`ovruf.run` is `ovruf trials` from Python. Every method runs on the same seeds, so the trials are paired
seed by seed. With `out` it also writes what the command writes: `trials.jsonl`, `summary.md`, the
plots and one log per trial, which the video below replays."""),
    ("code", """\
METHODS = ["ruf", "fruf", "ovruf", "predict"]
scripted = ovruf.run(METHODS, seeds=SEEDS, out=OUT / "scripted")
scripted"""),
    ("md", """\
The summary: success with its Wilson 95 % interval, how the other trials ended, and the mean time of
the successful ones."""),
    ("code", """\
def table(results):
    print(f"{'method':10} {'success':>8} {'95 % interval':>14} {'collision':>10} {'wall':>5} {'timeout':>8} "
          f"{'mean time':>10}")
    for row in results.summary():
        n = row["trials"]
        interval = f"[{100 * row['success_ci_low']:.0f}, {100 * row['success_ci_high']:.0f}] %"
        time = row["mean_time_to_goal"]
        mean_time = "-" if time is None or time != time else f"{time:.2f} s"
        print(f"{row['method']:10} {row['successes']:>5}/{n:<2} {interval:>14} "
              f"{round(row['collision_rate'] * n):>10} {round(row['wall_rate'] * n):>5} "
              f"{round(row['timeout_rate'] * n):>8} {mean_time:>10}")


table(scripted)"""),
    ("md", """\
The paired tests: for every two methods, the seeds only one of them succeeded on, and the exact McNemar
test on those. On 20 seeds only a large difference is significant; `SEEDS = range(100)` is the
protocol's full run."""),
    ("code", """\
for test in scripted.paired_tests():
    print(f"{test['a']:>8} vs {test['b']:<8} only {test['a']}: {test['a_only']:2}  only {test['b']}: "
          f"{test['b_only']:2}  p = {test['p']:.3g}")"""),
    ("md", """\
## The heading field

The heading F each method gives a robot standing anywhere near the opponent of the crossing scene at
t = 2.6 s, as in the paper's figures. `main([...])` is the command line, `ovruf field ...`, called in
this process, so it knows `predict`."""),
    ("code", """\
main(["field", "--method", "ovruf,predict", "--scenario", "crossing", "--time", "2.6",
      "--window=-1.5,2.5,-1.25,1.25", "--grid", "0.1", "--out", str(OUT / "field.png")])
display(Image(filename=str(OUT / "field.png")))"""),
    ("md", """\
The opponent moves down at 0.4 m/s. The rings are drawn where it is, in both panels; `predict`'s cases
sit 0.2 m lower than OV-RUF's, around where it will be in half a second."""),
    ("md", """\
## One trial, watched

A seed where OV-RUF and `predict` end differently (the first one, if any), replayed from the stored logs
with `mujoco.Renderer`: the trail coloured by case, the heading as a white arrow, the rings of the
opponent each method answers to."""),
    ("code", """\
outcome = {(r["method"], r["seed"]): r["outcome"] for r in scripted.records}
differ = [s for s in SEEDS if outcome["ovruf", s] != outcome["predict", s]]
seed = differ[0] if differ else SEEDS[0]
print(f"seed {seed}: ovruf {outcome['ovruf', seed]}, predict {outcome['predict', seed]}")
video = OUT / f"seed{seed}.mp4"
main(["render", "--results", str(OUT / "scripted"), "--seed", str(seed), "--methods", "ovruf,predict",
      "--panel", "400x320", "--out", str(video), "--no-progress"])
Video(str(video), embed=True, width=800)"""),
    ("md", """\
The rings drawn are on the opponent each method answers to, where it is; `predict` steers by a ring
centred ahead of it, and can cut through where the opponent still is. On these seeds that costs it more
collisions than OV-RUF: the summary and the paired tests above say how many, and how sure."""),
    ("md", """\
## Opponents that chase: `pursue`

The same methods and seeds, the opponents now heading for the robot (their turn at most 2 rad/s) instead
of following their drawn paths. A seed keeps its start, target and the opponents' starts, so each method
meets the same scenes as above."""),
    ("code", """\
pursue = ovruf.run(METHODS, seeds=SEEDS, opponent_behavior="pursue", out=OUT / "pursue", logs=False)
table(pursue)"""),
    ("code", """\
before = {row["method"]: row["successes"] for row in scripted.summary()}
for row in pursue.summary():
    print(f"{row['method']:8} success {before[row['method']]:2} of {row['trials']} scripted, "
          f"{row['successes']:2} pursued")"""),
    ("md", """\
## Where next

- `predict` from the command line: put its cell in a file and pass it as a plugin,
  `ovruf trials --plugin predict.py --methods ovruf,predict,predict:horizon=1` (and `plugins=[...]` in
  `ovruf.run`, which Ray's workers need).
- `results/tutorial/scripted/summary.md` is the run's report; `ovruf.sweep` studies a parameter such as
  `horizon` on the same seeds.
- The documentation: the [tutorial](../docs/tutorial.md), the [Python API](../docs/api.md) and
  [plugins](../docs/plugins.md)."""),
]


def build() -> nbformat.NotebookNode:
    """The notebook, clean: no outputs, no execution counts, stable cell ids."""
    cells = []
    for i, (kind, source) in enumerate(CELLS):
        cell = new_markdown_cell(source) if kind == "md" else new_code_cell(source)
        cell.id = f"cell-{i:02d}"
        cells.append(cell)
    return new_notebook(cells=cells, metadata={
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"}})


if __name__ == "__main__":
    nbformat.write(build(), NOTEBOOK)
    print(NOTEBOOK)
