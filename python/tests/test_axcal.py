"""The Python module against the command line: the same numbers, the same
bytes, the same errors. The CLI binary is $AXCAL_BIN (default
target/release/axcal, built by `cargo test --release`); a missing binary
fails these tests, it does not skip them."""

from __future__ import annotations

import concurrent.futures
import csv
import json
import math
import multiprocessing
import os
import pickle
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import axcal

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures"
BIN = Path(os.environ.get("AXCAL_BIN", ROOT / "target" / "release" / "axcal"))

QUICK = {"seed": 3, "trials": 20, "estimators": ["closed-form", "circle", "chain"], "robot": "industrial6", "grid": {"sigma": [0.01, 0.04]}}


def cli(*args: str, ok: bool = True) -> subprocess.CompletedProcess:
    assert BIN.is_file(), f"the axcal binary {BIN} is missing: build it with `cargo build --release` (or set AXCAL_BIN)"
    p = subprocess.run([str(BIN), *args], capture_output=True, text=True)
    if ok:
        assert p.returncode == 0, p.stderr
    return p


def sans_provenance(doc):
    """A result document without its `provenance` (the run's own command line,
    input hashes and wall times, which differ between any two runs by design):
    a parsed dict with the key removed, or for text the rest re-serialised,
    so that equal texts mean every other number and string is equal."""
    d = json.loads(doc) if isinstance(doc, str) else dict(doc)
    prov = d.pop("provenance", None)
    if prov is not None:
        assert prov["axcal_version"] and prov["length_unit"] and prov["angle_unit"] == "deg"
    return json.dumps(d, indent=1) if isinstance(doc, str) else d


def close(a, b, path="$", tol=1e-12):
    """Recursive comparison of two JSON documents: same keys, same strings, numbers within tol (relative above 1)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a.keys()) == list(b.keys()), f"{path}: keys {list(a)} != {list(b)}"
        for k in a:
            close(a[k], b[k], f"{path}.{k}", tol)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]", tol)
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        assert a == b, f"{path}: {a!r} != {b!r}"
    else:
        assert abs(a - b) <= tol * max(1.0, abs(a), abs(b)), f"{path}: {a!r} != {b!r}"


def read_columns(path: Path, n_joints: int):
    """The measurement file read with Python's csv module (not axcal's reader)."""
    rows = [r for r in csv.reader(l for l in path.read_text().splitlines() if l and not l.startswith("#"))]
    head = [h.strip().lower() for h in rows[0]]
    col = {h: i for i, h in enumerate(head)}
    body = rows[1:]
    pts = np.array([[float(r[col[c]]) for c in "xyz"] for r in body])
    q = None
    if "q1" in col:
        q = np.array([[float(r[col[f"q{k}"]]) for k in range(1, n_joints + 1)] for r in body])
    return dict(points=pts, pose=[r[col["pose"]] for r in body], joint=[int(r[col["joint"]]) for r in body], target=[r[col["target"]] for r in body], readings=q)


WAM_DATA = ROOT.parent / "shared" / "datasets" / "jacobi-wam"


def wam_calibration(tmp: Path) -> Path:
    """The real WAM data, converted on the fly by the project's own converter
    (the repository keeps no copy): skipped, saying so, where the public
    dataset is absent; a failure on CI, which has it."""
    src = WAM_DATA / "3D_WAM_uncalibrated_grid_cleaned.csv"
    if not src.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI: the WAM dataset is missing at {WAM_DATA}")
        pytest.skip(f"the WAM dataset is absent ({src} not found)")
    out = tmp / "calibration.csv"
    subprocess.run([sys.executable, str(FIX / "jacobi-wam" / "convert.py"), str(src), str(out)], check=True)
    return out


CASES = [("example", m) for m in ("closed-form", "circle", "chain")] + [("example-readings", "chain"), ("jacobi-wam", "chain")]


@pytest.mark.parametrize("fixture,method", CASES)
def test_identify_from_arrays_equals_the_cli(tmp_path, fixture, method):
    d = FIX / fixture
    meas = wam_calibration(tmp_path) if fixture == "jacobi-wam" else d / "measurements.csv"
    out = tmp_path / "result.json"
    cli("identify", "--robot", str(d / "robot.toml"), "--measurements", str(meas), "--out", str(out), "--method", method, "--quiet")
    want = json.loads(out.read_text())
    robot = axcal.Robot.from_toml(d / "robot.toml")
    data = axcal.Dataset(**read_columns(meas, len(robot.joints)))
    cal = axcal.identify(robot, data, method=method)
    close(sans_provenance(json.loads(cal.to_json())), sans_provenance(want))
    # The arrays are the file's fields.
    np.testing.assert_allclose(cal.axes_point, [a["point"] for a in want["axes"]], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cal.axes_direction, [a["direction"] for a in want["axes"]], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cal.targets, list(want["targets"].values()), rtol=1e-12)
    np.testing.assert_allclose(cal.joint_values, list(want["joint_values"].values()), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cal.residuals, [p["r"] for p in want["residuals"]["points"]], rtol=1e-12, atol=1e-15)
    assert cal.dh["theta"].tolist() == [r["theta"] for r in want["dh"]]
    assert cal.mdh.shape == (len(want["mdh"]),)
    if method != "closed-form":
        np.testing.assert_allclose(cal.axes_direction_std_urad, [a["direction_std_urad"] for a in want["axes"]], rtol=1e-12)


def test_from_csv_gives_the_cli_file_byte_for_byte(tmp_path):
    d = FIX / "example"
    out = tmp_path / "result.json"
    cli("identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"), "--out", str(out), "--quiet")
    robot = axcal.Robot.from_toml(d / "robot.toml")
    cal = axcal.identify(robot, axcal.Dataset.from_csv(d / "measurements.csv", robot))
    assert sans_provenance(cal.to_json()) == sans_provenance(out.read_text())


def test_verify_equals_the_cli(tmp_path):
    d = FIX / "example"
    res = tmp_path / "result.json"
    cli("identify", "--robot", str(d / "robot.toml"), "--measurements", str(d / "measurements.csv"), "--out", str(res), "--quiet")
    vout = tmp_path / "verify.json"
    cli("verify", "--robot", str(d / "robot.toml"), "--result", str(res), "--measurements", str(d / "validation.csv"), "--out", str(vout))
    want = json.loads(vout.read_text())
    robot = axcal.Robot.from_toml(d / "robot.toml")
    cal = axcal.Calibration.from_json_file(res, robot)
    v = cal.verify(axcal.Dataset.from_csv(d / "validation.csv", robot))
    for k in ("count", "mean", "rms", "p95", "max"):
        assert v.after_stats[k] == pytest.approx(want["after"][k], rel=1e-12)
        assert v.before_stats[k] == pytest.approx(want["before"][k], rel=1e-12)
    assert v.after.tolist() == pytest.approx([p["after"] for p in want["points"]], rel=1e-12)


def test_simulate_equals_the_cli_files(tmp_path):
    cli("simulate", "--preset", "industrial6", "--noise", "0.02", "--seed", "5", "--poses", "8", "--readings", "--out-dir", str(tmp_path))
    s = axcal.simulate("industrial6", seed=5, noise=0.02, poses=8, readings=True)
    assert s.robot.to_toml() == (tmp_path / "robot.toml").read_text()
    strip = lambda t: [l for l in t.splitlines() if not l.startswith("#")]  # noqa: E731 (the CLI's comment names its command)
    assert strip(s.data.to_csv()) == strip((tmp_path / "measurements.csv").read_text())
    assert strip(s.validation.to_csv()) == strip((tmp_path / "validation.csv").read_text())
    assert s.truth.to_json() == (tmp_path / "truth.json").read_text()
    # and the simulated data identify as the CLI's files do
    cal = axcal.identify(s.robot, s.data)
    out = tmp_path / "r.json"
    cli("identify", "--robot", str(tmp_path / "robot.toml"), "--measurements", str(tmp_path / "measurements.csv"), "--out", str(out), "--quiet")
    assert sans_provenance(cal.to_json()) == sans_provenance(out.read_text())


def test_robot_from_values_equals_the_file():
    f = axcal.Robot.from_toml(FIX / "example" / "robot.toml")
    r = axcal.Robot(f.joints, name=f.name, length_unit=f.length_unit, home_q=f.home_q, nominal=f.nominal)
    assert r.to_toml() == f.to_toml()
    t = axcal.Robot(["R", "P"], length_unit="m", tracker={"sigma_range": 0.00001, "sigma_angle_urad": 2.5}, home_q=[90.0, 0.5])
    assert t.home_q.tolist() == [90.0, 0.5]
    assert "sigma_angle_urad = 2.5" in t.to_toml()


def test_study_equals_the_cli_csv_byte_for_byte(tmp_path):
    cfg = tmp_path / "quick.toml"
    cfg.write_text(
        'seed = 3\ntrials = 20\nestimators = ["closed-form", "circle", "chain"]\nrobot = "industrial6"\n\n[grid]\nsigma = [0.01, 0.04]\n'
    )
    cli("study", "--config", str(cfg), "--out", str(tmp_path / "out"))
    want = (tmp_path / "out" / "study.csv").read_text()
    assert axcal.study(cfg).csv == want
    res = axcal.study(QUICK)
    assert res.csv == want
    assert res.markdown.splitlines()[:4] == (tmp_path / "out" / "study.md").read_text().splitlines()[:4]
    t = res.to_numpy()
    assert len(t) == 6 and t["estimator"].tolist() == ["closed-form", "circle", "chain"] * 2
    assert t["trials"].tolist() == [20] * 6
    # shard files: the CLI's partials and Python's are the same but for the timings
    cli("study", "--config", str(cfg), "--out", str(tmp_path / "s1"), "--shard", "1/3")
    untimed = lambda text: [b[:3] + [{k: v for k, v in b[3].items() if k != "seconds"}] for b in json.loads(text)["blocks"]]  # noqa: E731
    mine = axcal.study(QUICK, shard=(1, 3)).to_json()
    assert untimed(mine) == untimed((tmp_path / "s1" / "partials-1-of-3.json").read_text())
    assert json.loads(mine)["config"] == json.loads((tmp_path / "s1" / "partials-1-of-3.json").read_text())["config"]
    # and Python merges the CLI's shard files with its own
    parts = [axcal.study(QUICK, shard="0/3"), tmp_path / "s1", axcal.study(QUICK, shard=(2, 3)).to_json()]
    assert axcal.study_merge(parts).csv == want


def test_shards_through_process_and_thread_pools_merge_to_the_unsharded_run():
    want = axcal.study(QUICK).csv
    ctx = multiprocessing.get_context("spawn")  # a fork would copy a process whose thread pool is running
    with concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        parts = list(ex.map(axcal.study, [QUICK] * 4, [(i, 4) for i in range(4)]))
    assert axcal.study_merge(reversed(parts)).csv == want
    with concurrent.futures.ThreadPoolExecutor(max_workers=3) as ex:
        parts = list(ex.map(lambda i: axcal.study(QUICK, shard=(i, 3), threads=1), range(3)))
    assert axcal.study_merge(parts).csv == want
    p = pickle.loads(pickle.dumps(parts[1]))
    assert p.to_json() == parts[1].to_json() and p.shard == (1, 3)
    with pytest.raises(axcal.OptionsError, match="missing"):
        axcal.study_merge(parts[:2])
    with pytest.raises(axcal.OptionsError, match="two shards"):
        axcal.study_merge(parts + [parts[0]])
    other = axcal.study({**QUICK, "seed": 4}, shard=(0, 3))
    with pytest.raises(axcal.OptionsError, match="another study"):
        axcal.study_merge([other, parts[1], parts[2]])


def test_progress_and_the_gil_is_released():
    seen = []
    axcal.study(QUICK, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (40, 40) and all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))
    # While a study runs in another thread, this thread runs Python code.
    ticks = 0
    t = threading.Thread(target=lambda: axcal.study({**QUICK, "trials": 40}, threads=1))
    t.start()
    time.sleep(0.01)
    while t.is_alive():
        ticks += 1
        time.sleep(0.0005)
    t.join()
    assert ticks > 20, f"the main thread ran only {ticks} times during the study: the GIL was held"


def test_a_failing_progress_callback_raises():
    def boom(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        axcal.study(QUICK, progress=boom)


def cli_error(*args: str) -> str:
    p = cli(*args, ok=False)
    assert p.returncode == 2, p
    line = p.stderr.strip().splitlines()[-1]
    return line[len("axcal: error: ") :] if line.startswith("axcal: error: ") else line


def test_bad_files_raise_with_the_cli_message(tmp_path):
    robot = tmp_path / "robot.toml"
    robot.write_text('joints = ["R", "X"]\n')
    with pytest.raises(axcal.InputError) as e:
        axcal.Robot.from_toml(robot)
    assert e.value.file == str(robot) and e.value.line == 1 and "joint 2" in e.value.problem
    assert e.value.message == cli_error("identify", "--robot", str(robot), "--measurements", str(robot), "--out", str(tmp_path / "o.json"))

    good = FIX / "example" / "robot.toml"
    meas = tmp_path / "m.csv"
    lines = (FIX / "example" / "measurements.csv").read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[4], "abc")
    meas.write_text("\n".join(lines) + "\n")
    with pytest.raises(axcal.InputError) as e:
        axcal.Dataset.from_csv(meas, axcal.Robot.from_toml(good))
    assert (e.value.file, e.value.line) == (str(meas), 6)
    assert e.value.message == cli_error("identify", "--robot", str(good), "--measurements", str(meas), "--out", str(tmp_path / "o.json"))
    assert str(e.value) == e.value.message

    with pytest.raises(axcal.AxcalError) as e:  # InputError (exit 2) since #11; FileError before
        axcal.Robot.from_toml(tmp_path / "absent.toml")
    assert e.value.file == str(tmp_path / "absent.toml")
    assert e.value.message == cli_error("identify", "--robot", str(tmp_path / "absent.toml"), "--measurements", str(good), "--out", str(tmp_path / "o.json"))

    cfg = tmp_path / "s.toml"
    cfg.write_text("seed = 1\ntrials = 5\n[grid]\nsigmaa = [0.1]\n")
    with pytest.raises(axcal.InputError) as e:
        axcal.study(cfg)
    assert e.value.line == 4 and e.value.message == cli_error("study", "--config", str(cfg), "--out", str(tmp_path / "so"))


def test_bad_arrays_raise_with_row_and_line():
    robot = axcal.Robot.from_toml(FIX / "example" / "robot.toml")
    cols = read_columns(FIX / "example" / "measurements.csv", 6)
    cols["points"][17, 2] = np.inf
    with pytest.raises(axcal.InputError) as e:
        axcal.identify(robot, axcal.Dataset(**cols))
    assert (e.value.file, e.value.line, e.value.row) == ("<arrays>", 19, 17)
    assert e.value.problem == "column 'z': 'inf' is not a finite number"
    cols = read_columns(FIX / "example" / "measurements.csv", 6)
    cols["joint"][3] = 9
    with pytest.raises(axcal.InputError, match="joint 9 does not exist") as e:
        axcal.Dataset(**cols, robot=robot)
    assert e.value.row == 3
    with pytest.raises(axcal.OptionsError):
        axcal.Dataset(points=np.zeros((3, 2)), pose=["a"] * 3, joint=[1] * 3, target=["t"] * 3)
    with pytest.raises(axcal.InputError, match="joint 2 is"):
        axcal.Robot(["R", "Q"])
    with pytest.raises(axcal.OptionsError, match="--method"):
        axcal.identify(robot, axcal.Dataset(**read_columns(FIX / "example" / "measurements.csv", 6)), method="magic")


def test_degenerate_data_raise_calibration_error():
    s = axcal.simulate("industrial6", seed=2, poses=5)
    pts = s.data.points.copy()
    j2 = s.data.joint == 2
    pts[j2] = pts[j2][0]  # joint 2 never moved
    bad = axcal.Dataset(points=pts, pose=s.data.pose, joint=s.data.joint, target=s.data.target)
    with pytest.raises(axcal.AxcalError) as e:
        axcal.identify(s.robot, bad)
    assert "joint 2" in str(e.value) or "sweep '2'" in str(e.value)


def dh_fk(nominal, q_deg):
    """Standard DH forward kinematics (theta + q, d, a, alpha; degrees), written here independently."""
    T = np.eye(4)
    for (th, d, a, al, _b), q in zip(nominal, q_deg):
        t, al = math.radians(th + q), math.radians(al)
        ct, st, ca, sa = math.cos(t), math.sin(t), math.cos(al), math.sin(al)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


def test_compensate_equals_the_cli(tmp_path):
    d = FIX / "example-readings"
    robot = axcal.Robot.from_toml(d / "robot.toml")
    cal = axcal.identify(robot, axcal.Dataset.from_csv(d / "measurements.csv", robot))
    flange = cal.result["nominal_registration"]["targets_flange"]
    qs = [robot.home_q + dq for dq in ([5, -10, 8, 15, -20, 30], [-12, 6, -4, -25, 18, -40])]
    goals = np.array([(dh_fk(robot.nominal, q) @ np.r_[flange["S1"], 1.0])[:3] for q in qs])
    goals = np.vstack([goals, [[1e5, 0.0, 0.0]]])  # and one far out of reach
    c = cal.compensate(["S1"] * 3, goals)
    assert c["q"].shape == (3, 6) and c["filtered"].shape == (3, 3)
    assert c["status"].tolist()[:2] == ["ok", "ok"] and c["status"][2] == "unreachable" and np.all(np.isnan(c["q"][2]))
    assert np.all(c["residual_um"][:2] <= 1.0)
    res, tgt = tmp_path / "r.json", tmp_path / "t.csv"
    res.write_text(cal.to_json())
    tgt.write_text("id,target,x,y,z\n" + "".join(f"g{i},S1,{float(g[0])!r},{float(g[1])!r},{float(g[2])!r}\n" for i, g in enumerate(goals)))
    out = cli("compensate", "--robot", str(d / "robot.toml"), "--result", str(res), "--targets", str(tgt)).stdout
    rows = list(csv.DictReader(out.splitlines()))
    assert [r["status"] for r in rows] == c["status"].tolist()
    np.testing.assert_allclose(c["q"][:2], [[float(r[f"q{k}_deg"]) for k in range(1, 7)] for r in rows[:2]], atol=2e-9)
    np.testing.assert_allclose(c["filtered"][:2], [[float(r[f"{a}_mm"]) for a in ("fx", "fy", "fz")] for r in rows[:2]], atol=2e-6)
    np.testing.assert_allclose(c["sigma_min"][:2], [float(r["sigma_min_mm_per_rad"]) for r in rows[:2]], atol=2e-4)
    with pytest.raises(axcal.OptionsError, match="not in the result"):
        cal.compensate(["nope"], goals[:1])


def test_pandas_is_optional(monkeypatch):
    if os.environ.get("CI") == "true":
        import pandas as pd  # CI installs it: a missing pandas fails there
    else:
        pd = pytest.importorskip("pandas", reason="pandas is not installed in this environment")
    robot = axcal.Robot.from_toml(FIX / "example" / "robot.toml")
    data = axcal.Dataset.from_csv(FIX / "example" / "measurements.csv", robot)
    df = data.to_pandas()
    again = axcal.Dataset.from_pandas(df, robot)
    assert sans_provenance(axcal.identify(robot, again).to_json()) == sans_provenance(axcal.identify(robot, data).to_json())
    t = axcal.study(QUICK).to_pandas()
    assert list(t["estimator"]) == ["closed-form", "circle", "chain"] * 2
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="needs pandas"):
        data.to_pandas()
    assert len(axcal.study(QUICK)) == 6  # everything else works without it
