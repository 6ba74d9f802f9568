"""runners/bench_peers.py: the contenders alternate, an absent peer is skipped with a message, and the
installed peers run end to end on a tiny budget (no timing asserted)."""

import importlib.util
import json
import math
import sys

import mujoco
import pytest
from conftest import REPO

PEERS = REPO / "runners" / "bench_peers.py"
ABSENT = "ovruf_no_such_peer_module"
TINY = dict(seconds=0.01, seeds=1, nsim=2)


def _load():
    sys.path.insert(0, str(REPO / "runners"))  # bench_peers imports its sibling bench modules
    spec = importlib.util.spec_from_file_location("bench_peers", PEERS)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_peers"] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def _falling_ball(mod, calls, name):
    """A real MuJoCo contender: a free ball stepping at 2 ms; each call is logged with its budget."""
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)

    def measure(budget):
        calls.append((name, budget.seconds))

        def step(_):
            mujoco.mj_step(model, data)
            return 1, model.opt.timestep

        return {f"{name} ball": mod._until_spent(step, budget.seconds)}

    return mod.Contender(name, "mujoco", "", measure)


def test_an_absent_peer_is_skipped_with_a_message_and_never_measured():
    mod = _load()
    calls = []
    absent = mod.Contender("ghost", ABSENT, "pip install ghost", lambda b: calls.append("ghost") or {})
    out = mod.peers([absent, _falling_ball(mod, calls, "ball")], mod.Budget(**TINY), repeats=1,
                    load_reader=lambda: 0.0)
    assert out["skipped"] == {"ghost": f"skipped: ghost is not installed ({ABSENT} cannot be imported; "
                                       "pip install ghost)"}
    assert "ghost" not in calls
    assert list(out["rows"]) == ["ball ball"]
    assert out["skipped"]["ghost"] in mod.table(out)


def test_the_contenders_alternate_after_a_warm_up_and_each_row_has_both_units():
    mod = _load()
    calls = []
    contenders = [_falling_ball(mod, calls, "a"), _falling_ball(mod, calls, "b")]
    out = mod.peers(contenders, mod.Budget(**TINY), repeats=3, load_reader=lambda: 0.0)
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
    mod = _load()
    out = mod.peers([_falling_ball(mod, [], "a")], mod.Budget(**TINY), repeats=1, load_reader=lambda: 99.0)
    assert out["rows"]["a ball"]["not_to_quote"] == f"load average 99.00 above the {out['cores']} cores"
    assert "not to be quoted: load average 99.00" in mod.table(out)


def test_every_installed_peer_runs_on_a_tiny_budget(tmp_path, capsys):
    mod = _load()
    out_file = tmp_path / "peers.json"
    assert mod.main(["--seconds", "0.01", "--seeds", "1", "--nsim", "2", "--methods", "ruf",
                     "--repeats", "1", "--json", str(out_file)]) == 0
    data = json.loads(out_file.read_text())
    printed = capsys.readouterr().out
    peers = {c.peer for c in mod.CONTENDERS}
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
    mod = _load()
    with pytest.raises(SystemExit) as exc:
        mod.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
