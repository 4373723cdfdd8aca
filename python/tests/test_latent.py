"""Latent joint angles (``identify --joint-angles latent``, issue #21 item 3)
from Python: ``Calibration.predict(commanded=)`` against the CLI's ``verify``
point by point, and against the blend written out here from the result
file's own weights (θ = q + w (c − q), ``joint_angles.joints[].weight``),
the files read with Python's csv and json modules."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import axcal
from test_axcal import cli


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """120 simulated free poses with 20″ reading noise beside exact commands, identified latent."""
    d = tmp_path_factory.mktemp("latent")
    cli(
        "simulate", "--preset", "ur-like", "--seed", "5", "--out-dir", str(d), "--readings", "--free-poses", "120",
        "--targets", "1", "--noise", "0.005", "--reading-noise-arcsec", "20",
    )  # fmt: skip
    robot, res = d / "robot.toml", d / "r.json"
    cli(
        "identify", "--robot", str(robot), "--measurements", str(d / "measurements.csv"),
        "--joint-angles", "latent", "--out", str(res), "--quiet",
    )  # fmt: skip
    r = axcal.Robot.from_toml(robot)
    return d, r, axcal.Calibration.from_json_file(res, r), res


def test_predict_with_commanded_is_verify_and_the_files_blend(run, tmp_path):
    d, robot, cal, res = run
    val = d / "validation.csv"
    with open(val, newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    n = len(robot.joints)
    assert "c1" in rows[0], "the validation file carries the commanded angles"
    q = np.array([[float(r[f"q{j + 1}"]) for j in range(n)] for r in rows])
    c = np.array([[float(r[f"c{j + 1}"]) for j in range(n)] for r in rows])
    xyz = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    targets = [r["target"] for r in rows]
    out = tmp_path / "v.json"
    cli("verify", "--robot", str(d / "robot.toml"), "--result", str(res), "--measurements", str(val), "--out", str(out))
    after = np.array([p["after"] for p in json.loads(out.read_text())["points"]])
    got = np.linalg.norm(xyz - cal.predict(q, target=targets, commanded=c), axis=1)
    assert np.allclose(got, after, rtol=1e-12, atol=1e-12), np.max(np.abs(got - after))
    # the blend from the file's weights, applied here, predicted at the blended readings
    joints = json.loads(res.read_text())["joint_angles"]["joints"]
    w = np.zeros(n)
    for jt in joints:
        w[jt["joint"] - 1] = jt["weight"]
    assert np.all((w > 0.0) & (w <= 1.0)), w
    blended = q + w * (c - q)
    mine = np.linalg.norm(xyz - cal.predict(blended, target=targets), axis=1)
    # (formed here in degrees: a reading of up to 300° rounds at 6e-14° ≈ 1e-15 rad, ~1e-12 mm at
    # a metre's lever per joint, measured 1.3e-12: 1e-11 mm)
    assert np.allclose(mine, after, rtol=0.0, atol=1e-11), np.max(np.abs(mine - after))
    # the commands matter: at the readings alone the errors are the reading noise's (20″)
    at_readings = np.linalg.norm(xyz - cal.predict(q, target=targets), axis=1)
    assert np.sqrt(np.mean(at_readings**2)) > 3.0 * np.sqrt(np.mean(after**2))
