"""Variance components from Python (issue #21 item 6): ``identify(...,
variance_components=...)`` gives the CLI's numbers (the result file of
``axcal identify --variance-components`` on the same files, read with
Python's json module), ``Calibration.variance_components`` exposes each
component's σ and its 1σ, and a bad list is an OptionsError with the CLI's
message."""

from __future__ import annotations

import json

import numpy as np
import pytest

import axcal
from test_axcal import cli


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("variance")
    cli(
        "simulate", "--preset", "industrial6", "--out-dir", str(d), "--seed", "3", "--noise", "0.02",
        "--readings", "--free-poses", "40", "--targets", "3", "--pose-repeatability", "0.015",
    )  # fmt: skip
    res = d / "r.json"
    cli(
        "identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"),
        "--variance-components", "auto", "--out", str(res), "--quiet",
    )  # fmt: skip
    return d, json.loads(res.read_text())


def test_components_match_the_cli(run):
    d, file = run
    r = axcal.Robot.from_toml(d / "robot.toml")
    cal = axcal.identify(r, d / "measurements.csv", variance_components="auto")
    v = cal.variance_components
    assert v is not None and v["converged"]
    want = file["variance_components"]
    assert [c["component"] for c in want["components"]] == list(v["components"])
    for c in want["components"]:
        got = v["components"][c["component"]]
        assert got["sigma"] == pytest.approx(c["sigma"], rel=1e-9)
        assert got["std"] == pytest.approx(c["std"], rel=1e-9)
        assert got["unit"] == c["unit"] and got["rows"] == c["rows"]
        assert 0 < got["std"] < got["sigma"]
    k = len(want["components"])
    assert v["correlation"].shape == (k, k)
    np.testing.assert_allclose(v["correlation"], np.array(want["correlation"]), rtol=0, atol=1e-12)
    # the simulated σs within 4 quoted 1σ
    assert abs(v["components"]["isotropic"]["sigma"] - 0.02) <= 4 * v["components"]["isotropic"]["std"]
    assert abs(v["components"]["repeatability"]["sigma"] - 0.015) <= 4 * v["components"]["repeatability"]["std"]


def test_off_by_default_and_bad_lists_refused(run):
    d, _ = run
    r = axcal.Robot.from_toml(d / "robot.toml")
    assert axcal.identify(r, d / "measurements.csv").variance_components is None
    for bad in ["foo", "isotropic,isotropic", "range,angle"]:
        with pytest.raises(axcal.OptionsError, match="--variance-components"):
            axcal.identify(r, d / "measurements.csv", variance_components=bad)


def test_a_component_at_its_boundary_has_no_std(tmp_path):
    # no simulated repeatability: "auto" asks for it, the rounds hold it at
    # its boundary; its std is None (a TypeError before the review of 7fceebc)
    cli(
        "simulate", "--preset", "industrial6", "--out-dir", str(tmp_path), "--seed", "3", "--noise", "0.02",
        "--readings", "--free-poses", "40", "--targets", "3",
    )  # fmt: skip
    r = axcal.Robot.from_toml(tmp_path / "robot.toml")
    v = axcal.identify(r, tmp_path / "measurements.csv", variance_components="auto").variance_components
    rep = v["components"]["repeatability"]
    assert rep["at_boundary"] and rep["std"] is None
    iso = v["components"]["isotropic"]
    assert not iso["at_boundary"] and 0 < iso["std"] < iso["sigma"]
