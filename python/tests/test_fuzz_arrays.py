"""Fuzz of the Python module's array inputs (issue #25), with hypothesis.

Every array a user hands the module (a dataset's points, joints, readings
and sigmas; compensate's positions and seeds; a robot's nominal table and
home) is given NaN, ±inf, extreme numbers, wrong shapes, zero-size arrays,
non-contiguous views and wrong dtypes. The contract is the CLI's: the call
either succeeds with finite results, or raises one of axcal's errors
(:class:`axcal.AxcalError`, whose message is one line, ``FILE:LINE:``-located
for array data as ``<arrays>:LINE``) — never another exception, a crash or
a hang — and the caller's arrays are left as they were.

Seeded (``derandomize``) so every run draws the same cases; about a hundred
cases per input, a few seconds in all. Hypothesis' own ``deadline`` is off
(one slow case must not be called flaky), so a hang is caught by ``call``'s
watchdog instead: every module call has ``CALL_TIMEOUT_S`` to return.
"""

from __future__ import annotations

import faulthandler
import math
import pathlib
import pickle
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import axcal

ROOT = pathlib.Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures" / "example-readings"

SETTINGS = settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck), database=None)

EXTREMES = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 1e300, 1e-320]


@pytest.fixture(scope="module")
def base():
    robot = axcal.Robot.from_toml(FIX / "robot.toml")
    data = axcal.Dataset.from_csv(FIX / "measurements.csv", robot)
    val = axcal.Dataset.from_csv(FIX / "validation.csv", robot)
    cal = axcal.identify(robot, data)
    return robot, data, val, cal


def one_line(e: axcal.AxcalError) -> None:
    msg = e.message
    assert "\n" not in msg.strip(), msg
    longest = max((len(w) for w in "".join(c if c.isdigit() else " " for c in msg).split()), default=0)
    assert longest <= 20, f"a {longest}-digit number in: {msg}"
    assert not msg.endswith("…"), f"cut: {msg}"


def finite_tree(v, where="") -> None:
    if isinstance(v, float):
        assert math.isfinite(v), f"{where} = {v}"
    elif isinstance(v, dict):
        for k, x in v.items():
            finite_tree(x, f"{where}.{k}")
    elif isinstance(v, list):
        for i, x in enumerate(v):
            finite_tree(x, f"{where}[{i}]")


@st.composite
def mutated(draw, a: np.ndarray):
    """`a` spoiled one way: values, shape, size, layout or dtype."""
    a = np.array(a)
    op = draw(st.sampled_from(["values", "shape", "empty", "strided", "fortran", "dtype", "nested"]))
    if op == "values" and a.size:
        b = a.astype(float).copy()
        k = draw(st.integers(1, min(5, b.size)))
        for _ in range(k):
            i = draw(st.integers(0, b.size - 1))
            b.flat[i] = draw(st.sampled_from(EXTREMES))
        return op, b
    if op == "shape":
        shapes = [(a.size,), (1, a.size), (max(a.size // 2, 1), 2), a.shape + (1,), (a.shape[0], a.shape[-1] + 1) if a.ndim > 1 else (a.size + 1,)]
        shape = draw(st.sampled_from(shapes))
        flat = np.resize(a.astype(float).ravel(), int(np.prod(shape)))
        return op, flat.reshape(shape)
    if op == "empty":
        return op, np.zeros((0,) + a.shape[1:], dtype=float)
    if op == "strided":
        big = np.repeat(a, 2, axis=0)
        v = big[::2]
        assert not v.flags["C_CONTIGUOUS"] or v.size <= 1
        return op, v
    if op == "fortran":
        return op, np.asfortranarray(a)
    if op == "dtype":
        dt = draw(st.sampled_from([np.float32, np.int32, np.int64, np.uint8, bool, complex, object, "U8"]))
        try:
            return op, a.astype(dt)
        except (ValueError, OverflowError, TypeError):
            return op, a.astype(object)
    return op, [list(map(str, r)) if np.ndim(r) else str(r) for r in a.tolist()]


def snapshot(x):
    """The caller's array as bytes (dtype, shape, layout and every bit, NaN included)."""
    return pickle.dumps(x)


def unchanged(before, after) -> None:
    assert pickle.dumps(after) == before, "the caller's array was changed"


# Per-call bound of the watchdog: generous (the slowest call here, identify or
# iso9283_evaluate on a fixture, takes well under 1 s in release; a loaded CI
# machine may be ten times slower), so only a hang reaches it.
CALL_TIMEOUT_S = 30.0
# The backstop after it, for a call that hangs holding the GIL (the worker
# thread then never lets `join` return): faulthandler's C watchdog dumps every
# thread's stack and ends the process with exit 1 (the run fails, never blocks).
HARD_TIMEOUT_S = CALL_TIMEOUT_S + 30.0


def call(fn, *args, **kw):
    """fn's result, or None after one of axcal's errors (checked); a test failure
    when fn does not return within CALL_TIMEOUT_S (a hang)."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn(*args, **kw)
        except BaseException as e:  # handed to the caller's thread below
            out["error"] = e

    worker = threading.Thread(target=run, name=f"axcal-call-{getattr(fn, '__name__', fn)}", daemon=True)
    faulthandler.dump_traceback_later(HARD_TIMEOUT_S, exit=True)
    try:
        worker.start()
        worker.join(CALL_TIMEOUT_S)
    finally:
        faulthandler.cancel_dump_traceback_later()
    if worker.is_alive():
        pytest.fail(f"{getattr(fn, '__qualname__', fn)} did not return within {CALL_TIMEOUT_S:g} s (a hang)", pytrace=False)
    if "error" in out:
        e = out["error"]
        if isinstance(e, axcal.AxcalError):
            one_line(e)
            return None
        raise e
    return out["value"]


def dataset_columns(d: axcal.Dataset):
    return dict(points=d.points, pose=list(d.pose), joint=d.joint, target=list(d.target), readings=d.readings, sigma=None)


@pytest.mark.parametrize("column", ["points", "joint", "readings", "sigma"])
@SETTINGS
@given(data=st.data())
def test_dataset_columns(base, column, data):
    robot, d, _, _ = base
    cols = dataset_columns(d)
    if column == "sigma":
        cols["sigma"] = np.full(len(d), 0.01)
    op, bad = data.draw(mutated(cols[column]))
    cols[column] = bad
    before = snapshot(bad)
    ds = call(axcal.Dataset, robot=robot, **cols)
    unchanged(before, bad)
    if ds is None:
        return
    # accepted: identify either refuses or gives finite figures
    cal = call(axcal.identify, robot, ds)
    if cal is not None:
        finite_tree(cal.result.get("axes"), "axes")
        assert np.all(np.isfinite(cal.axes_point)) and np.all(np.isfinite(cal.axes_direction))


@pytest.mark.parametrize("column", ["points", "joint", "readings"])
@SETTINGS
@given(data=st.data())
def test_verify_columns(base, column, data):
    robot, _, val, cal = base
    cols = dataset_columns(val)
    op, bad = data.draw(mutated(cols[column]))
    cols[column] = bad
    before = snapshot(bad)
    ds = call(axcal.Dataset, robot=robot, **cols)
    unchanged(before, bad)
    if ds is None:
        return
    v = call(cal.verify, ds)
    if v is not None:
        assert np.all(np.isfinite(np.asarray(v.after, dtype=float)))


@pytest.mark.parametrize("which", ["points", "seeds"])
@SETTINGS
@given(data=st.data())
def test_compensate_arrays(base, which, data):
    robot, _, _, cal = base
    names = cal.target_names
    pts = np.array([[700.0, 100.0, 900.0], [650.0, -50.0, 1000.0], [800.0, 0.0, 1100.0]])
    seeds = np.tile(np.array(robot.home_q, dtype=float), (3, 1))
    targets = [names[i % len(names)] for i in range(3)]
    arrays = {"points": pts, "seeds": seeds}
    op, bad = data.draw(mutated(arrays[which]))
    arrays[which] = bad
    before = snapshot(bad)
    out = call(cal.compensate, targets, arrays["points"], seeds=arrays["seeds"])
    unchanged(before, bad)
    if out is not None:
        ok = out["status"] == "ok"
        assert np.all(np.isfinite(out["q"][ok])) and np.all(np.isfinite(out["filtered"][ok]))


@pytest.mark.parametrize("which", ["nominal", "home_q"])
@SETTINGS
@given(data=st.data())
def test_robot_arrays(base, which, data):
    robot, _, _, _ = base
    nominal = np.array(robot.nominal, dtype=float)[:, :4]
    home = np.array(robot.home_q, dtype=float)
    arrays = {"nominal": nominal, "home_q": home}
    op, bad = data.draw(mutated(arrays[which]))
    arrays[which] = bad
    before = snapshot(bad)
    r = call(axcal.Robot, robot.joints, length_unit=robot.length_unit, home_q=arrays["home_q"], nominal=arrays["nominal"])
    unchanged(before, bad)
    if r is not None:
        assert np.all(np.isfinite(r.home_q))
        if r.nominal is not None:
            assert np.all(np.isfinite(np.nan_to_num(r.nominal, nan=0.0)))
