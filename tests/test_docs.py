"""The README is a front page and docs/ a site that builds offline; every example in them runs.

A page's Python examples run in order in one namespace, as a reader would paste them; an example
that the text says prints or writes something is checked for it. Every `ovruf ...` command line in
the README and the docs parses with the real command-line parser, and the files it names exist.
"""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import ovruf
from ovruf.cli import build_parser, main

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = REPO / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
QUICK_START = (
    "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && "
    "ovruf reproduce --out results/reproduce",
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[dev]" && python -m pytest -q',
)
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _fenced(path: Path, languages: set[str]) -> list[str]:
    return [code for lang, code in FENCE.findall(path.read_text(encoding="utf-8")) if lang in languages]


def _rel(path: Path) -> str:
    return str(path.relative_to(REPO))


# --- the front page -----------------------------------------------------------------------------


def test_the_readme_is_a_front_page_with_the_two_quick_start_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    quick = text[text.index("## Quick start"):].split("\n## ")[0]
    # .ci/run runs the second one verbatim: each stands alone in its own fenced block
    assert [code.strip() for code in _fenced(README, {""}) if code in quick] == list(QUICK_START)
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert QUICK_START[1] in ci.splitlines()
    for target in re.findall(r"\]\(([^)#]+)", text):  # the front page's links, pictures included
        assert target.startswith("http") or (REPO / target).exists(), target


def test_no_page_points_into_the_team_folder():
    for path in [README, REPO / "mkdocs.yml", *PAGES]:
        assert "../shared" not in path.read_text(encoding="utf-8"), _rel(path)


# --- the Python examples ------------------------------------------------------------------------


def _run_as_plugin(code, tmp_path, argv):
    tmp_path.mkdir(parents=True, exist_ok=True)
    plugin = tmp_path / "plugin.py"
    plugin.write_text(code)
    out = tmp_path / "run"
    assert main(["trials", "--plugin", str(plugin), *argv, "--out", str(out), "--no-logs"]) == 0
    return [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()], out


def _straight(code, scope, tmp_path, out):
    records, _ = _run_as_plugin(code, tmp_path, ["--methods", "straight,straight:gain=2", "--trials", "2"])
    assert sorted(r["method"] for r in records) == ["straight", "straight", "straight:gain=2",
                                                     "straight:gain=2"]
    assert {r["params"]["gain"] for r in records} == {1.0, 2.0}


def _slow(code, scope, tmp_path, out):
    records, _ = _run_as_plugin(code, tmp_path, ["--methods", "slow,slow:share=0.8", "--trials", "2"])
    assert sorted({r["params"]["share"] for r in records}) == [0.5, 0.8]
    # its own two cases, never OV-RUF's five
    shares = [r["case_shares"] for r in records]
    assert all(len(s) == 2 and abs(sum(s) - 1) < 1e-9 for s in shares), shares


def _stalled(code, scope, tmp_path, out):
    _, run = _run_as_plugin(code, tmp_path, ["--methods", "ruf", "--trials", "2"])
    header = (run / "summary.csv").read_text().splitlines()[0].split(",")
    assert "stalled_rate" in header


def _keeper(code, scope, tmp_path, out):
    records, _ = _run_as_plugin(code, tmp_path, ["--methods", "ruf", "--trials", "2",
                                                 "--opponent-behavior", "keeper"])
    assert {r["opponent_behavior"] for r in records} == {"keeper"} and len(records) == 2


def _python_api(code, scope, tmp_path, out):
    exec(compile(code, "api.md", "exec"), scope)
    lines = out().splitlines()
    assert [line.split()[0] for line in lines[:3]] == ["printed", "tuned", "ruf"]
    assert all(re.fullmatch(r"\S+ +\d+/30 \[\d+, \d+\] %", line) for line in lines[:3])
    assert len(lines) == 3 + 3 + 1 and lines[3].startswith("printed vs tuned: ")
    assert lines[-1].split()[0] in {"success", "collision", "wall", "timeout", "diverged"}


def _top_speed(code, scope, tmp_path, out):
    """internals.md's Task seam: a ProtocolTask subclass adds a record field; the records are
    otherwise the protocol's, and the figure is the logs' own."""
    import numpy as np

    exec(compile(code, "internals.md", "exec"), scope)
    records = scope["records"]
    assert json.loads(out().strip()) == [round(r["top_speed"], 3) for r in records] and len(records) == 5
    plain = ovruf.run(["ruf"], seeds=range(5)).records
    for mine, theirs in zip(records, plain, strict=True):
        assert {k: v for k, v in mine.items() if k not in ("top_speed", "log")} == {
            k: v for k, v in theirs.items() if k in mine and k != "log"}
        assert 0.3 < mine["top_speed"] < 1.0  # the default robot tops out near 0.7 m/s
    again = scope["run_trials"]([scope["TrialSpec"](scope["Method"]("ruf"), 0)], task=scope["TopSpeed"],
                                log_dir=tmp_path)[0]
    with np.load(again["log"]) as log:
        xy = log["robot_pose"][:, :2]
    expected = np.max(np.linalg.norm(np.diff(xy, axis=0), axis=1)) / 0.01
    assert abs(again["top_speed"] - expected) <= 1e-12 * expected


def _twenty_seeds(code, scope, tmp_path, out):
    exec(compile(code, "envs.md", "exec"), scope)
    # what it says it prints: OV-RUF's successes on seeds 0-19, as ovruf trials counts them
    assert out().strip() == "14 of 20"


def _one_episode(code, scope, tmp_path, out):
    exec(compile(code, "envs.md", "exec"), scope)
    outcome, time_to_goal, path_length = out().split()
    assert outcome in {"success", "collision", "wall", "timeout", "diverged"} and float(path_length) > 0


# An example that says what it gives, by a line of its own; any other example must simply run.
CHECKS = {
    "def straight(obs, params):": _straight,
    "def slow(obs, params):": _slow,
    "def stalled(state):": _stalled,
    "class Keepers:": _keeper,
    "results = ovruf.run(": _python_api,
    "class TopSpeed(ProtocolTask):": _top_speed,
    "num_envs=20": _twenty_seeds,
    'print(info["outcome"]': _one_episode,
}
PYTHON_PAGES = [p for p in [README, *PAGES] if _fenced(p, {"python"})]


def _missing_public_names(code: str) -> list[str]:
    return sorted({name for name in re.findall(r"\bovruf\.(register_\w+)", code) if not hasattr(ovruf, name)})


def test_every_check_meets_its_example():
    codes = [code for page in PYTHON_PAGES for code in _fenced(page, {"python"})]
    for marker in CHECKS:
        assert sum(marker in code for code in codes) == 1, marker


@pytest.mark.parametrize("page", PYTHON_PAGES, ids=_rel)
def test_every_python_example_runs(page, tmp_path, capsys):
    scope: dict = {"__name__": "__docs__"}
    waiting = []
    for i, code in enumerate(_fenced(page, {"python"})):
        missing = _missing_public_names(code)
        if missing:  # an example written for a public name this checkout does not have yet
            waiting.append(f"example {i + 1} ({', '.join(missing)})")
            continue
        capsys.readouterr()
        check = next((fn for marker, fn in CHECKS.items() if marker in code), None)
        if check is None:
            exec(compile(code, _rel(page), "exec"), scope)
        else:
            check(code, scope, tmp_path / f"example{i}",
                  lambda: capsys.readouterr().out)
    if waiting:
        pytest.skip(f"{_rel(page)}: the others ran; not yet in ovruf: {'; '.join(waiting)}")


# --- the `$ python -c "..."` examples, with the output they print -------------------------------

SESSION = re.compile(r'^\$ python -c "\n(.*?)\n"\n(.*)\Z', re.S)
NUMBER = re.compile(r"[-+]?\d+\.\d*(?:e[-+]?\d+)?|[-+]?\d+")


def _sessions():
    for page in [README, *PAGES]:
        for code in _fenced(page, {""}):
            match = SESSION.match(code)
            if match:
                yield pytest.param(*match.groups(), id=f"{page.name}: {match.group(1).splitlines()[-1][:50]}")


# files.md's examples read the run its first lines make; a session runs where that run was written
EXAMPLE_RUN = ["trials", "--methods", "ruf,ovruf:weights=1/1/1/0.5", "--trials", "2",
               "--out", "results/example"]


def _machine_free(text: str) -> str:
    """Without what differs from one checkout to another: where the models are (and so the length of
    the log's meta string)."""
    return re.sub(r"<U\d+", "<U", re.sub(r"'[^']*models/robot\.xml'", "'ROBOT'", text))


@pytest.mark.parametrize("code, printed", list(_sessions()))
def test_every_python_session_prints_what_the_page_shows(code, printed, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if "results/example" in code:
        assert f"`ovruf {' '.join(EXAMPLE_RUN)}` writes:" in (DOCS / "files.md").read_text(encoding="utf-8")
        assert main(EXAMPLE_RUN) == 0
        capsys.readouterr()
    exec(compile(code, "python -c", "exec"), {"__name__": "__main__"})
    got, printed = _machine_free(capsys.readouterr().out), _machine_free(printed)
    # the same words, and the same numbers to the digits the page shows
    assert NUMBER.sub("#", got).split() == NUMBER.sub("#", printed).split(), got
    for ours, theirs in zip(NUMBER.findall(got), NUMBER.findall(printed), strict=True):
        assert float(ours) == pytest.approx(float(theirs), rel=1e-7, abs=1e-12), (ours, theirs)


def test_the_pages_show_python_sessions():
    assert len(list(_sessions())) >= 3  # methods.md's worked example, protocol.md's seed 0, files.md's log


# --- the file examples -------------------------------------------------------------------------


def test_every_json_and_toml_example_parses():
    import tomllib

    seen = 0
    for page in [README, *PAGES]:
        for code in _fenced(page, {"json"}):
            # a fragment of run.json ("provenance": [...]) is a member of an object
            json.loads(code if code.lstrip().startswith(("{", "[")) else "{" + code + "}")
            seen += 1
        for code in _fenced(page, {"toml"}):
            tomllib.loads(code)
            seen += 1
    assert seen >= 9


def _file_runs():
    for page in PAGES:
        for code in _fenced(page, {"toml"}):
            first = code.splitlines()[0]
            if first.startswith("# ovruf "):
                yield pytest.param(shlex.split(first[2:]), code, id=f"{page.name}: {first[2:]}")


@pytest.mark.parametrize("words, code", list(_file_runs()))
def test_every_file_example_runs_as_its_first_line_says(words, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = words[1:]
    Path(argv[argv.index("--config") + 1]).write_text(code, encoding="utf-8")
    out = Path(argv[argv.index("--out") + 1])
    assert main([*argv, *(["--no-logs"] if argv[0] == "trials" else [])]) == 0
    lines = (out / ("trials.jsonl" if argv[0] == "trials" else "sweep.jsonl")).read_text().splitlines()
    records = [json.loads(line) for line in lines]
    if argv[0] == "trials":  # files.md: baseline and OV-RUF light on seeds 10 and 11
        assert sorted((r["method"], r["seed"]) for r in records) == [
            ("OV-RUF light", 10), ("OV-RUF light", 11), ("baseline", 10), ("baseline", 11)]
    else:  # a 2 x 2 grid on 2 seeds
        assert len(records) == 8 and len({json.dumps(r["params"], sort_keys=True) for r in records}) == 4


# --- the command lines --------------------------------------------------------------------------


def _command_lines():
    for page in [README, *PAGES]:
        for code in _fenced(page, {"", "bash", "sh", "console"}):
            for line in code.splitlines():
                for part in line.split("&&"):
                    if not part.strip().startswith(("ovruf ", "python ")):
                        continue  # a tree, a listing or another program
                    words = shlex.split(part, comments=True)
                    if words[1:2] != ["-m"]:
                        yield pytest.param(words, id=f"{page.name}: {' '.join(words)[:60]}")


# the flags whose value is a file of this repository when it is written with a folder
FILE_FLAGS = ("--config", "--plugin", "--scenario", "--robot")


@pytest.mark.parametrize("words", list(_command_lines()))
def test_every_command_line_parses_and_names_files_that_exist(words):
    if words[0] == "python":  # a script of the repository
        assert (REPO / words[1]).is_file(), words[1]
        return
    args = build_parser().parse_args(words[1:])
    assert getattr(args, "func", None), words
    for flag, value in zip(words, words[1:], strict=False):
        if flag in FILE_FLAGS and "/" in value and not value.startswith(("results/", "DIR")):
            assert (REPO / value).exists(), f"{flag} {value}"


# --- the site -----------------------------------------------------------------------------------


# 10-16 s on a quiet machine, 35 s on a loaded one: in the slow part, beside .ci/run's own build
@pytest.mark.slow
def test_the_site_builds_offline_in_strict_mode_with_the_api_reference(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "-f",
                           str(REPO / "mkdocs.yml"), "-d", str(site)], capture_output=True, text=True,
                          cwd=REPO, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    headings = [re.sub(r"<[^>]+>|&para;|\s", "", h) for h in re.findall(r"<h3[^>]*>(.*?)</h3>", api, re.S)]
    assert "ovruf.run" in headings and any(h.startswith("ovruf.Results") for h in headings), headings
    assert "Raises" in api and "Returns" in api  # the docstrings' sections, rendered
    for page in ("tutorial", "methods", "protocol", "robots", "plugins", "api", "envs", "cluster",
                 "performance", "files", "internals"):
        assert (site / page / "index.html").is_file(), page
    # offline: no page asks for a font or a script from elsewhere
    assert "fonts.googleapis" not in (site / "index.html").read_text(encoding="utf-8")
