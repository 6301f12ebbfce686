"""The bruce command line: what users type parses (issue 15.11)."""

import json
import subprocess
import sys

import pytest

from bruce_experiments.cli import build_parser, join_numeric_options
from bruce_experiments.scenario import parse_cmd, parse_push


@pytest.mark.parametrize("argv", [
    ["scenario", "--cmd", "-0.2,0.1,0", "--push", "-12,0,8,0.1", "--out", "x"],
    ["scenario", "--cmd", "-0.2", "0.1", "0", "--push", "-12", "0", "8", "0.1", "--out", "x"],
    ["scenario", "--cmd=-0.2,0.1,0", "--push=-12,0,8,0.1", "--out", "x"],  # the old form still works
])
def test_negative_numbers_parse_as_users_type_them(argv):
    args = build_parser().parse_args(join_numeric_options(argv))
    assert parse_cmd(args.cmd) == [(0.0, -0.2, 0.1, 0.0)]
    p = parse_push(args.push[0])
    assert (p.fx, p.fy, p.t0, p.duration) == (-12.0, 0.0, 8.0, 0.1)


def test_other_options_are_left_alone():
    argv = ["scenario", "--cmd", "cmds.txt", "--seed", "-1", "--out", "x"]
    assert join_numeric_options(argv) == argv


def test_a_scenario_with_a_negative_command_runs(tmp_path):
    out = subprocess.run([sys.executable, "-m", "bruce_experiments.cli", "scenario", "--inproc", "--duration", "0.6",
                          "--walk-at", "0.1", "--cmd", "-0.1", "0", "0", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["scenario"]["commands"] == [[0.0, -0.1, 0.0, 0.0]]


def test_sweep_options_reach_the_sweeps(monkeypatch, tmp_path):
    """bruce bench robustness / bruce calibrate hand --workers/--address/--parts to the sweep layer; a bench
    leaves DIR/meta.json (what was measured where) beside its JSON."""
    import json

    from bruce_experiments import bench_robustness, calibrate, cli

    seen = {}
    monkeypatch.setattr(bench_robustness, "run", lambda out, **kw: seen.setdefault("bench", kw))
    monkeypatch.setattr(calibrate, "run", lambda out, **kw: seen.setdefault("calibrate", kw))
    out = tmp_path / "bench"
    assert cli.main(["bench", "robustness", "--out", str(out), "--workers", "1", "--parts", "pushes,mass"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["bench"] == "robustness" and meta["cpus"] >= 1 and len(meta["commit"]) >= 7
    assert seen["bench"]["workers"] == 1 and seen["bench"]["address"] is None
    assert seen["bench"]["parts"] == ("pushes", "mass")
    assert cli.main(["calibrate", "--address", "tcp://127.0.0.1:8786"]) == 0
    assert seen["calibrate"] == {"workers": None, "address": "tcp://127.0.0.1:8786"}
    with pytest.raises(SystemExit):  # one or the other
        build_parser().parse_args(["calibrate", "--workers", "2", "--address", "tcp://127.0.0.1:8786"])


def test_bruce_sweep_is_a_command():
    out = subprocess.run([sys.executable, "-m", "bruce_experiments.cli", "sweep", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--workers" in out.stdout and "--address" in out.stdout, out.stderr
