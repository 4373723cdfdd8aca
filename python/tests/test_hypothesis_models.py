"""Hypothesis fuzz of the newer Python functions (issue #25): the models'
``joint_tables``, ``joint_correction``, ``drift_at``, ``drift_span`` and
``predict(times=)``, and ``iso9283_plan`` / ``iso9283_evaluate``, given NaN,
±inf, extreme numbers, wrong shapes, zero-size arrays, non-contiguous views,
wrong dtypes and values of the wrong type.

The contract is test_fuzz_arrays.py's: a call either returns finite numbers
(NaN only where documented: a table outside its calibrated range) or raises
one of axcal's errors (:class:`axcal.AxcalError`) with a one-line message
naming what was wrong; never another exception (numpy's ValueError, PyO3's
OverflowError or PanicException), a crash or a hang; the caller's arrays are
left as they were. Seeded (``derandomize``): every run draws the same cases.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import axcal
from test_axcal import cli
from test_fuzz_arrays import EXTREMES, call, mutated, snapshot, unchanged

ROOT = pathlib.Path(__file__).resolve().parents[2]
PLAN_ROBOT = ROOT / "fixtures" / "plan" / "robot.toml"

SETTINGS = settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck), database=None)

#: values of the wrong kind for a scalar argument (an index, a count, a seed, an edge)
SCALARS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0, -1, 1, 2, 3, 1.5, 2**31, 2**63, 2**64, 2**70, -(2**70), True, False, None, "2", "", "x", [1], (), {}, b"1", 1j]


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """A simulated run with a curve table on joint 2 and a tracker drift, identified with both
    (small: 120 free poses, one target)."""
    d = tmp_path_factory.mktemp("hypothesis-models")
    cli(
        "simulate", "--preset", "ur-like", "--out-dir", str(d), "--readings", "--free-poses", "120",
        "--targets", "1", "--noise", "0.005", "--inject", "2:curve=0.02,40", "--drift-mm", "0.1", "--drift-poses", "40",
    )  # fmt: skip
    res = d / "r.json"
    cli(
        "identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"),
        "--terms", "2:curve:10deg:30arcsec", "--drift", "2", "--out", str(res), "--quiet",
    )  # fmt: skip
    robot = axcal.Robot.from_toml(d / "robot.toml")
    cal = axcal.Calibration.from_json_file(res, robot)
    assert 2 in cal.joint_tables and cal.drift_span is not None, "the fixture models a table on joint 2 and a drift"
    return robot, cal


def finite_or_nan_outside(values: np.ndarray, q: np.ndarray, rng) -> None:
    """A table's values: finite inside its calibrated range, NaN (documented) outside, never ±inf."""
    v = np.asarray(values, dtype=float)
    assert not np.any(np.isinf(v)), v
    inside = np.isfinite(q) & (q >= rng[0]) & (q <= rng[1])
    assert np.all(np.isfinite(v[inside])), (q[inside], v[inside])


def test_joint_tables_and_drift_span_are_finite(models):
    _, cal = models
    for j, t in cal.joint_tables.items():
        lo, hi = t["range"]
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, (j, t["range"])
        assert np.all(np.diff(t["q"]) > 0) and t["q"][0] >= lo - 1e-9 and t["q"][-1] <= hi + 1e-9
        for k in ("correction", "shape"):
            assert np.all(np.isfinite(t[k])), (j, k)
    (t0, t1), breaks = cal.drift_span
    assert math.isfinite(t0) and math.isfinite(t1) and t0 <= t1 and all(math.isfinite(b) for b in breaks)


@SETTINGS
@given(data=st.data())
def test_joint_correction_inputs(models, data):
    robot, cal = models
    table = cal.joint_tables[2]
    lo, hi = table["range"]
    q = np.linspace(lo, hi, 7)
    which = data.draw(st.sampled_from(["q", "joint"]))
    joint: object = 2
    if which == "q":
        _, q = data.draw(mutated(q))
    else:
        joint = data.draw(st.sampled_from(SCALARS + [len(robot.joints), len(robot.joints) + 1]))
    before = snapshot(q)
    out = call(cal.joint_correction, joint, q)
    unchanged(before, q)
    if out is None:
        return
    qa = np.asarray(q, dtype=float)
    assert out.shape == qa.shape, (out.shape, qa.shape)
    finite_or_nan_outside(out, qa, (lo, hi))


def rigid(m: np.ndarray) -> None:
    assert np.all(np.isfinite(m)), m
    r = m[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), r.shape)
    assert np.allclose(np.swapaxes(r, -1, -2) @ r, eye, atol=1e-9), "not a rotation"
    assert np.allclose(m[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], m[..., 3, :].shape))


@SETTINGS
@given(data=st.data())
def test_drift_at_times(models, data):
    _, cal = models
    (t0, t1), _ = cal.drift_span
    times = np.linspace(t0, t1, 5)
    _, times = data.draw(mutated(times))
    before = snapshot(times)
    out = call(cal.drift_at, times)
    unchanged(before, times)
    if out is not None:
        rigid(np.asarray(out, dtype=float))


@SETTINGS
@given(data=st.data())
def test_predict_times(models, data):
    robot, cal = models
    (t0, t1), _ = cal.drift_span
    lo, hi = cal.joint_tables[2]["range"]
    home = np.array(robot.home_q, dtype=float)
    q = np.tile(home, (4, 1))
    q[:, 1] = np.linspace(lo, hi, 4)
    times = np.linspace(t0, t1, 4)
    _, times = data.draw(mutated(times))
    before = snapshot(times)
    out = call(cal.predict, q, times=times)
    unchanged(before, times)
    if out is not None:
        assert out.shape == (4, len(cal.target_names), 3)
        assert np.all(np.isfinite(out)), out


@pytest.fixture(scope="module")
def iso_run(tmp_path_factory):
    """A planned ISO 9283 test of the plan fixture's cell (3 cycles, a cube about a given
    centre) and its simulated measurements, read as a Dataset."""
    d = tmp_path_factory.mktemp("hypothesis-iso")
    test = d / "test.csv"
    plan = axcal.iso9283_plan(PLAN_ROBOT, cube="auto", centre=(850.0, 150.0, 1290.0), cycles=3)
    plan.write(test)
    cli("simulate", "--robot", str(PLAN_ROBOT), "--iso", str(test), "--repeatability", "0.01", "--out-dir", str(d / "sim"))
    robot = axcal.Robot.from_toml(d / "sim" / "robot.toml")
    data = axcal.Dataset.from_csv(d / "sim" / "iso.csv", robot)
    return robot, data, test, plan


def finite_doc(v, where="") -> None:
    if isinstance(v, float):
        assert math.isfinite(v), f"{where} = {v}"
    elif isinstance(v, dict):
        for k, x in v.items():
            finite_doc(x, f"{where}.{k}")
    elif isinstance(v, list):
        for i, x in enumerate(v):
            finite_doc(x, f"{where}[{i}]")


@SETTINGS
@given(data=st.data())
def test_iso9283_plan_options(iso_run, data):
    robot, _, _, plan = iso_run
    opts: dict = {"cube": plan.edge, "centre": np.array(plan.centre, dtype=float), "cycles": 3}
    which = data.draw(st.sampled_from(["cube", "centre", "cycles", "orientation", "tcp"]))
    if which == "centre":
        _, opts["centre"] = data.draw(mutated(opts["centre"]))
    elif which == "orientation":
        opts["orientation"] = data.draw(
            st.one_of(
                st.lists(st.sampled_from(EXTREMES + [0.0, 90.0, -180.0, 720.0]), min_size=0, max_size=5),
                st.sampled_from(["", "x", "1,2", "1,2,3,4", "nan,0,0", "0,inf,0", "1e308,0,0", "0,,0", "180,0,0", "-180,90,0"]),
            )
        )
    elif which == "tcp":
        opts["tcp"] = data.draw(st.sampled_from(["S1", "S2", "", "nope", "S1\n", "x" * 500]))
    else:
        opts[which] = data.draw(st.sampled_from(SCALARS + ["auto", "AUTO", " 100", "100mm"]))
    before = snapshot(opts.get("centre"))
    p = call(axcal.iso9283_plan, robot, **opts)
    unchanged(before, opts.get("centre"))
    if p is not None:
        for a in (p.q, p.positions, p.centre):
            assert np.all(np.isfinite(np.asarray(a, dtype=float)))
        assert math.isfinite(p.edge) and p.edge > 0 and p.cycles >= 2


@SETTINGS
@given(data=st.data())
def test_iso9283_evaluate_inputs(iso_run, data):
    robot, ds, test, _ = iso_run
    which = data.draw(st.sampled_from(["points", "readings", "seed", "drift_cycles"]))
    kw: dict = {"commanded": test, "drift_cycles": 1}
    measurements = ds
    bad = None
    if which in ("points", "readings"):
        cols = dict(points=ds.points, pose=list(ds.pose), joint=ds.joint, target=list(ds.target), readings=ds.readings)
        if cols["readings"] is None:
            cols.pop("readings")
            which = "points"
        _, bad = data.draw(mutated(cols[which]))
        cols[which] = bad
        before = snapshot(bad)
        measurements = call(axcal.Dataset, robot=robot, **cols)
        unchanged(before, bad)
        if measurements is None:
            return
    else:
        kw[which] = data.draw(st.sampled_from(SCALARS))
    ev = call(axcal.iso9283_evaluate, robot, measurements, **kw)
    if ev is not None:
        finite_doc({k: v for k, v in ev.doc.items() if k != "provenance"}, "doc")
