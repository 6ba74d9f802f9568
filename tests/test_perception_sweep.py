"""runners/perception_sweep.py on a tiny grid (one method, two seeds, two cells): each cell is an engine
run directory under its own perception, the seeds are paired, and the CSV's rates and intervals are
those of the records, recounted here with scipy's Wilson interval. Real MuJoCo throughout."""

import csv
import json
import sys

import pytest
from conftest import REPO
from figcheck import catch_saves
from scipy.stats import binomtest

sys.path.insert(0, str(REPO / "runners"))
import perception_sweep  # noqa: E402

GRID = ["--methods", "uvf", "--seeds", "2", "--delays", "0,0.1", "--noises", "0.005"]


def _records(path):
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def test_a_tiny_grid_runs_paired_cells_and_its_csv_recounts_the_records(tmp_path, monkeypatch, capsys):
    out, table, figure = tmp_path / "run", tmp_path / "sweep.csv", tmp_path / "sweep.png"
    saves = catch_saves(monkeypatch)
    args = [*GRID, "--out", str(out), "--csv", str(table), "--figure", str(figure), "--no-progress"]
    assert perception_sweep.main(args) == 0
    rows = list(csv.DictReader(table.open(encoding="utf-8")))
    assert [(r["method"], float(r["delay_s"]), float(r["position_noise_m"])) for r in rows] == \
        [("uvf", 0.0, 0.005), ("uvf", 0.1, 0.005)]
    for r in rows:
        delay = float(r["delay_s"])
        cell = out / perception_sweep.cell_dir(delay, 0.005)
        records = _records(cell / "trials.jsonl")
        assert sorted(rec["seed"] for rec in records) == [0, 1]  # the same seeds in every cell
        for rec in records:
            assert rec["perception"] == r["perception"]
            assert rec["perception_params"]["delay"] == delay
            assert rec["perception_params"]["position_noise"] == 0.005
            assert rec["perception_params"]["missing"] == 0.02  # realistic's, not isolated
        k = sum(rec["outcome"] == "success" for rec in records)
        low, high = binomtest(k, 2).proportion_ci(0.95, method="wilson")
        assert (int(r["n"]), int(r["successes"])) == (2, k)
        assert float(r["success_rate"]) == pytest.approx(k / 2)
        assert float(r["wilson_low"]) == pytest.approx(low, abs=1e-3)
        assert float(r["wilson_high"]) == pytest.approx(high, abs=1e-3)
        hits = sum(rec["outcome"] == "collision" for rec in records)
        assert float(r["collision_rate"]) == pytest.approx(hits / 2)
    assert rows[0]["mcnemar_p"] == "1" and rows[0]["breaks"] == "False"  # the origin against itself
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(saves) == 1 and saves[0]["cut"] == [] and saves[0]["titles"][:1] == ["UVF"]
    assert "wrote" in capsys.readouterr().out

    # --resume runs nothing more and writes the same table
    before = table.read_text(encoding="utf-8")
    assert perception_sweep.main([*args, "--resume"]) == 0
    assert table.read_text(encoding="utf-8") == before
    for delay in (0, 0.1):
        assert len(_records(out / perception_sweep.cell_dir(delay, 0.005) / "trials.jsonl")) == 2


def test_isolate_sets_the_other_impairments_to_0():
    text = perception_sweep.perception(0.045, 0.0013, isolate=True)
    from ovruf.perception.registry import parse_perception
    params = parse_perception(text).params
    assert (params.delay, params.position_noise) == (0.045, 0.0013)
    assert (params.heading_noise, params.missing, params.command_loss) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("flag, value, message", [("--delays", "x", "--delays: expected"),
                                                   ("--methods", "nope", "--methods: nope"),
                                                   ("--seeds", "0", "--seeds: must be >= 1"),
                                                   ("--noises", "-1", "position_noise: must be >= 0")])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, flag, value, message):
    args = [*GRID, "--out", str(tmp_path / "run"), "--no-progress", flag, value]
    assert perception_sweep.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


def test_two_methods_in_one_batch_under_a_perception_each_get_the_records_they_get_alone():
    """Every cell of the sweep batches its methods together; uvf and orca run outside the compiled
    kernel, so their batch splits by method on the seen state."""
    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.navigation import Method

    specs = [TrialSpec(Method(name), 3, perception="realistic:delay=0.02") for name in ("uvf", "orca")]
    together = run_trials(specs, threads=1)
    alone = [run_trials([spec], threads=1)[0] for spec in specs]
    assert [r["method"] for r in together] == ["uvf", "orca"]
    assert together == alone
