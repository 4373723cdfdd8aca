"""identify(drift=...) from Python against the command line (issue #21, session 17):
``terms="auto"`` weighs a drift by default where the data have a time column, as
``identify --terms auto`` does, and ``drift="none"`` leaves it out as ``--drift
none`` does; ``drift``, ``drift_breaks`` and ``drift_stiffness`` give the CLI's
result file (to 1e-12) and its refusals, word for word (one check,
``IdentifyOptions::set_drift``, shared by both)."""

from __future__ import annotations

import json

import pytest

import axcal
from test_axcal import cli, close, sans_provenance


@pytest.fixture(scope="module")
def timed(tmp_path_factory):
    """A simulated run with a warm-up drift of the tracker and a time on every pose
    (small: 60 free poses, two targets)."""
    d = tmp_path_factory.mktemp("drift-option")
    cli(
        "simulate", "--preset", "ur-like", "--out-dir", str(d), "--readings", "--free-poses", "60",
        "--targets", "2", "--noise", "0.005", "--drift-mm", "0.05", "--drift-poses", "30", "--seed", "3",
    )  # fmt: skip
    header = next(l for l in (d / "measurements.csv").read_text().splitlines() if not l.startswith("#")).split(",")
    assert "time" in header or "order" in header, f"the fixture needs a time or order column: {header}"
    return d, axcal.Robot.from_toml(d / "robot.toml")


def drift_candidates(result: dict) -> list:
    sel = (result.get("terms") or {}).get("selection") or {}
    return [c for c in sel.get("candidates", []) if str(c.get("term", c.get("label", ""))).startswith("drift")]


CASES = [
    # (Python keyword arguments, CLI arguments)
    ({"terms": "auto"}, ["--terms", "auto"]),
    ({"terms": "auto", "drift": "none"}, ["--terms", "auto", "--drift", "none"]),
    ({"drift": 2}, ["--drift", "2"]),
    ({"drift": "auto", "drift_breaks": [0.5]}, ["--drift", "auto", "--drift-breaks", "0.5"]),
    ({"drift": 2, "drift_stiffness": 0.01}, ["--drift", "2", "--drift-stiffness", "0.01"]),
]


@pytest.mark.parametrize("kw,args", CASES)
def test_identify_with_drift_equals_the_cli(tmp_path, timed, kw, args):
    d, robot = timed
    out = tmp_path / "result.json"
    cli("identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"), *args, "--out", str(out), "--quiet")
    want = json.loads(out.read_text())
    data = axcal.Dataset.from_csv(d / "measurements.csv", robot)
    got = json.loads(axcal.identify(robot, data, **kw).to_json())
    close(sans_provenance(got), sans_provenance(want))
    if kw.get("terms") == "auto":
        # the default weighs a drift (drift:N candidates); "none" weighs none
        assert bool(drift_candidates(want)) == (kw.get("drift") != "none"), drift_candidates(want)
        assert drift_candidates(got) == drift_candidates(want)
    if "drift" in kw and kw["drift"] != "none":
        assert "drift" in want and "drift" in got


def test_drift_is_refused_as_by_the_cli(tmp_path, timed):
    d, robot = timed
    data = axcal.Dataset.from_csv(d / "measurements.csv", robot)
    for kw, args, needle in [
        ({"drift": "x"}, ["--drift", "x"], "--drift 'x': use auto, none or a number of knot intervals"),
        ({"drift": 0}, ["--drift", "0"], "--drift '0'"),
        ({"drift": "none", "drift_breaks": "1"}, ["--drift", "none", "--drift-breaks", "1"], "--drift none with --drift-breaks"),
        ({"drift": 2, "drift_breaks": "2,1"}, ["--drift", "2", "--drift-breaks", "2,1"], "--drift-breaks: the times must increase"),
        ({"drift": 2, "drift_stiffness": -1.0}, ["--drift", "2", "--drift-stiffness=-1.0"], "--drift-stiffness '-1.0'"),
    ]:
        p = cli("identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"), *args, "--out", str(tmp_path / "r.json"), ok=False)
        assert p.returncode == 2 and needle in p.stderr, (args, p.stderr)
        with pytest.raises(axcal.OptionsError) as e:
            axcal.identify(robot, data, **kw)
        assert needle in str(e.value) and str(e.value) in p.stderr, (kw, str(e.value), p.stderr)
    # what clap refuses in the CLI (--drift-breaks needs --drift) the shared check refuses here
    with pytest.raises(axcal.OptionsError, match="need --drift"):
        axcal.identify(robot, data, drift_breaks="1")
