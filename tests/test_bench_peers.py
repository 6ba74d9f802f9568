"""runners/bench_peers.py: the contenders alternate, an absent peer is skipped with a message, and the
installed peers run end to end on a tiny budget (no timing asserted)."""

import json
import math
import sys

import mujoco
import pytest
from conftest import REPO

sys.path.insert(0, str(REPO / "runners"))  # the bench modules import their siblings
import bench_peers  # noqa: E402

ABSENT = "ovruf_no_such_peer_module"
TINY = dict(seconds=0.01, seeds=1, nsim=2)


def _falling_ball(calls, name):
    """A real MuJoCo contender: a free ball stepping at 2 ms; each call is logged with its budget."""
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)

    def measure(budget):
        calls.append((name, budget.seconds))

        def step(_):
            mujoco.mj_step(model, data)
            return 1, model.opt.timestep

        return {f"{name} ball": bench_peers._until_spent(step, budget.seconds)}

    return bench_peers.Contender(name, "mujoco", "", measure)


def test_an_absent_peer_is_skipped_with_a_message_and_never_measured():
    calls = []
    absent = bench_peers.Contender("ghost", ABSENT, "pip install ghost",
                                   lambda b: calls.append("ghost") or {})
    out = bench_peers.peers([absent, _falling_ball(calls, "ball")], bench_peers.Budget(**TINY), repeats=1,
                            load_reader=lambda: 0.0)
    assert out["skipped"] == {"ghost": f"skipped: ghost is not installed ({ABSENT} cannot be imported; "
                                       "pip install ghost)"}
    assert "ghost" not in calls
    assert list(out["rows"]) == ["ball ball"]
    assert out["skipped"]["ghost"] in bench_peers.table(out)


def test_the_contenders_alternate_after_a_warm_up_and_each_row_has_both_units():
    calls = []
    contenders = [_falling_ball(calls, "a"), _falling_ball(calls, "b")]
    out = bench_peers.peers(contenders, bench_peers.Budget(**TINY), repeats=3, load_reader=lambda: 0.0)
    warm = min(TINY["seconds"], 0.05)
    # the warm-up round first, then rounds in turn, the order reversed every other round
    assert calls == [("a", warm), ("b", warm), ("a", 0.01), ("b", 0.01), ("b", 0.01), ("a", 0.01),
                     ("a", 0.01), ("b", 0.01)]
    for row in ("a ball", "b ball"):
        r = out["rows"][row]
        assert math.isfinite(r["us_per_step"]) and r["us_per_step"] > 0
        # a 2 ms step: 500 steps a simulated second
        assert math.isclose(r["ms_per_sim_s"], r["us_per_step"] * 500 / 1e3, rel_tol=0.5)
        assert r["load"] == [0.0, 0.0] and r["not_to_quote"] == ""


def test_a_row_measured_above_the_core_count_is_marked_not_to_be_quoted():
    out = bench_peers.peers([_falling_ball([], "a")], bench_peers.Budget(**TINY), repeats=1,
                            load_reader=lambda: 99.0)
    assert out["rows"]["a ball"]["not_to_quote"] == f"load average 99.00 above the {out['cores']} cores"
    assert "not to be quoted: load average 99.00" in bench_peers.table(out)


def test_every_installed_peer_runs_on_a_tiny_budget(tmp_path, capsys):
    out_file = tmp_path / "peers.json"
    assert bench_peers.main(["--seconds", "0.01", "--seeds", "1", "--nsim", "2", "--methods", "ruf",
                     "--repeats", "1", "--json", str(out_file)]) == 0
    data = json.loads(out_file.read_text())
    printed = capsys.readouterr().out
    peers = {c.peer for c in bench_peers.CONTENDERS}
    measured = {r["peer"] for r in data["rows"].values()}
    assert measured | set(data["skipped"]) == peers and not measured & set(data["skipped"])
    assert "ovruf" in measured and "ovruf trials, 1 methods x 1 seeds" in data["rows"]
    for row, r in data["rows"].items():
        assert r["us_per_step"] > 0 and r["ms_per_sim_s"] > 0, row
        assert f"| {row} |" in printed
    for message in data["skipped"].values():
        assert message in printed


@pytest.mark.parametrize("argv, message", [
    (["--peers", "ovruf,nosuch"], "--peers: unknown peer 'nosuch'"),
    (["--peers", ","], "--peers: name at least one peer"),
    (["--seconds", "0"], "--seconds: must be > 0"),
    (["--repeats", "0"], "--repeats: must be >= 1"),
    (["--methods", "ruf,nosuch"], "--methods: "),
])
def test_bad_flags_exit_2_with_a_message(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        bench_peers.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
