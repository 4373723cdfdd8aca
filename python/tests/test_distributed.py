"""Studies that outgrow one machine (#27): picklable objects, shard specs,
run_shard/study_merge, executors (ProcessPoolExecutor, Dask), retries, the
CLI's `study plan` / `study run`. Every distributed result is compared with
the single-process run byte for byte (study.csv; its timings excluded by
design), never with itself."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import pickle
import random
import re
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import axcal

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures"
BIN = Path(os.environ.get("AXCAL_BIN", ROOT / "target" / "release" / "axcal"))

# Small and quick (scara, 6 poses a sweep), yet two grid points, two
# estimators and 5 blocks of 10 trials each with a short last one.
SMALL = {
    "seed": 11,
    "trials": 47,
    "estimators": ["circle", "chain"],
    "robot": "scara",
    "validation_poses": 5,
    "grid": {"sigma": [0.01, 0.05], "poses": [6]},
}


SMALL_TOML = 'seed = 11\ntrials = 47\nestimators = ["circle", "chain"]\nrobot = "scara"\nvalidation_poses = 5\n[grid]\nsigma = [0.01, 0.05]\nposes = [6]\n'


def recipe(name: str) -> str:
    """The code block after `<!-- recipe: NAME -->` in docs/studies.md."""
    text = (ROOT / "docs" / "studies.md").read_text()
    m = re.search(r"<!-- recipe: " + name + r" -->\n```\w+\n(.*?)```", text, re.S)
    assert m, f"docs/studies.md has no recipe '{name}'"
    return m.group(1)


def cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    assert BIN.is_file(), f"the axcal binary {BIN} is missing: build it with `cargo build --release` (or set AXCAL_BIN)"
    p = subprocess.run([str(BIN), *args], capture_output=True, text=True, cwd=cwd)
    assert p.returncode == 0, p.stderr
    return p


@pytest.fixture(scope="module")
def single() -> axcal.StudyResult:
    """The single-process run: the reference every distributed run must equal."""
    return axcal.study(SMALL)


# --------------------------------------------------------------------------- pickles


def roundtrip(o):
    return pickle.loads(pickle.dumps(o, protocol=pickle.HIGHEST_PROTOCOL))


def test_robot_dataset_calibration_pickle_equal():
    r = axcal.Robot.from_toml(FIX / "example" / "robot.toml")
    d = axcal.Dataset.from_csv(FIX / "example" / "measurements.csv", r)
    cal = axcal.identify(r, d)
    r2, d2, cal2 = roundtrip((r, d, cal))  # one pickle: d2 and cal2 are bound to r2
    assert r2 == r and r2.to_toml() == r.to_toml() and repr(r2) == repr(r)
    assert d2 == d and d2.to_csv() == d.to_csv() and d2._source == d._source
    assert cal2 == cal and cal2.to_json() == cal.to_json()
    np.testing.assert_array_equal(cal2.covariance, cal.covariance)  # full precision, not the file's 6 decimals
    # the unpickled objects compute what the originals do, bit for bit
    # (the result's provenance holds wall times: compared without it)
    def sans(js):
        import json

        doc = json.loads(js)
        doc.pop("provenance")
        return doc

    assert sans(axcal.identify(r2, d2).to_json()) == sans(axcal.identify(r, d).to_json())
    assert roundtrip(d) == d and roundtrip(r) == r and roundtrip(cal) == cal  # one at a time
    # rows keep the lines of the file they were read from (errors name them)
    assert d2._robot_ref is r2 and cal2._robot is r2
    nat, nat2 = d._native[id(r._native)], d2._native[id(r2._native)]
    a, b = nat.rows(), nat2.rows()
    assert a[:6] == b[:6] and a[7] == b[7] and a[7] != list(range(2, len(a[7]) + 2))
    np.testing.assert_array_equal(a[6], b[6])  # σ (NaN where none)
    # inequality is seen: another dataset, another robot
    other = axcal.simulate("scara", seed=1)
    assert other.data != d and other.robot != r and roundtrip(other.truth) != cal


def test_calibration_pickle_refuses_a_malformed_covariance_name():
    # the covariance's names are typed coordinates: a pickled state whose names
    # were edited is refused with the name's place and what is wrong, not carried
    # as a string (before, any text came back as a parameter name)
    from axcal import _axcal

    r = axcal.Robot.from_toml(FIX / "example" / "robot.toml")
    d = axcal.Dataset.from_csv(FIX / "example" / "measurements.csv", r)
    cal = axcal.identify(r, d)
    json_text, (names, std, corr) = _axcal._calibration_state(cal._native)
    assert names == cal.parameter_names and names[0] == "axis 1 direction (tilt 1)"
    same = _axcal._calibration_restore(json_text, (names, std, corr), r._native)
    assert same.covariance()[0] == names
    cases = [
        ("axis 1 drection (tilt 1)", "is not a coordinate's name"),
        ("axis 01 direction (tilt 1)", "is not a coordinate's name"),
        ("axis 9 direction (tilt 1)", "names joint 9: the robot has joints 1..6"),
        ("target NOPE x", "names target 'NOPE': the result has no such target"),
    ]
    for bad, why in cases:
        edited = [bad] + names[1:]
        with pytest.raises(axcal.OptionsError) as e:
            _axcal._calibration_restore(json_text, (edited, std, corr), r._native)
        assert f"pickled calibration: covariance name 1 of {len(names)}:" in str(e.value) and why in str(e.value), str(e.value)


def test_simulation_and_unbound_dataset_pickle_equal():
    sim = axcal.simulate("industrial6", seed=5, noise=0.01, readings=True, validation=4)
    s2 = roundtrip(sim)
    assert (s2.robot, s2.data, s2.validation, s2.truth) == (sim.robot, sim.data, sim.validation, sim.truth)
    # a dataset made from arrays, with NaN σ and sweep labels, not bound to a robot
    pts = np.random.default_rng(3).normal(size=(4, 3)) * 1e3
    d = axcal.Dataset(pts, pose=["a", "a", "b,c", "b,c"], joint=[1, 1, 1, 1], target=["T1", "T2", "T1", "T2"], sigma=[0.01, float("nan"), 1e-17, 0.02], sweep=["s 1"] * 4)
    d2 = roundtrip(d)
    assert d2 == d
    np.testing.assert_array_equal(d2.points, pts)


def test_study_objects_pickle_equal(single):
    specs = axcal.study_plan(SMALL, shards=3)
    assert roundtrip(specs) == specs and [s.to_json() for s in roundtrip(specs)] == [s.to_json() for s in specs]
    parts = [axcal.run_shard(s) for s in specs]
    assert roundtrip(parts) == parts
    assert roundtrip(single) == single
    assert specs[0] != specs[1] and parts[0] != parts[1]


# --------------------------------------------------------------------------- plan / run_shard / merge


def test_study_plan_run_shard_merge_any_order(single):
    specs = axcal.study_plan(SMALL, shards=4)
    assert [s.shard for s in specs] == [(i, 4) for i in range(4)]
    assert sum(s.trials for s in specs) == 2 * SMALL["trials"]
    parts = [axcal.run_shard(s, threads=1) for s in specs]
    assert axcal.study_merge(parts).csv == single.csv
    for seed in range(3):
        order = parts[:]
        random.Random(seed).shuffle(order)
        assert axcal.study_merge(order).csv == single.csv
    # run_shard is a pure function of the spec: again, on more threads, from a re-read spec
    again = axcal.run_shard(axcal.StudySpec.from_json(specs[2].to_json()), threads=3)
    assert axcal.study_merge(parts[:2] + [again] + parts[3:]).csv == single.csv
    # a missing shard, a repeated one, a shard of another study: refused
    with pytest.raises(axcal.OptionsError, match="missing"):
        axcal.study_merge(parts[:3])
    with pytest.raises(axcal.OptionsError, match="two shards"):
        axcal.study_merge(parts + [parts[1]])
    other = axcal.run_shard(axcal.study_plan({**SMALL, "seed": 12}, shards=4)[0])
    with pytest.raises(axcal.OptionsError, match="another study"):
        axcal.study_merge(parts[1:] + [other])


def test_more_shards_than_blocks(single):
    specs = axcal.study_plan(SMALL, shards=13)  # 10 blocks: three shards are empty
    parts = [axcal.run_shard(s) for s in specs]
    assert sum(1 for s in specs if s.trials == 0) == 3
    assert axcal.study_merge(parts).csv == single.csv


def test_spec_carries_the_robot_file(tmp_path: Path):
    """A spec holds the robot file's text: the shard runs where the file is not."""
    robot = tmp_path / "cell" / "robot.toml"
    robot.parent.mkdir()
    robot.write_text(axcal.Robot.preset("scara").to_toml())
    study_file = robot.parent / "study.toml"
    study_file.write_text(
        'seed = 11\ntrials = 12\nestimators = ["circle", "chain"]\nrobot_file = "robot.toml"\nvalidation_poses = 5\n[grid]\nsigma = [0.01, 0.05]\nposes = [6]\n'
    )
    ref = axcal.study(study_file)
    specs = axcal.study_plan(study_file, shards=2)
    blobs = pickle.dumps(specs)
    robot.unlink()  # gone from disk
    parts = [axcal.run_shard(s) for s in pickle.loads(blobs)]
    assert axcal.study_merge(parts).csv == ref.csv


def test_cli_plan_run_merge_matches_python(tmp_path: Path, single):
    """The Slurm recipe of docs/studies.md without Slurm: `study plan`, one
    `study run` per array index (a shell loop), `study merge`."""
    (tmp_path / "study.toml").write_text(SMALL_TOML)
    script = f"""set -euo pipefail
AXCAL={BIN}
$AXCAL study plan --config study.toml --shards 3 --out specs
for SLURM_ARRAY_TASK_ID in 2 0 1; do
  $AXCAL study run specs/shard-$SLURM_ARRAY_TASK_ID-of-3.json --out parts --threads 1
done
$AXCAL study merge parts --out merged
"""
    p = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert sorted(f.name for f in (tmp_path / "parts").iterdir()) == [f"partials-{i}-of-3.json" for i in range(3)]
    assert (tmp_path / "merged" / "study.csv").read_text() == single.csv
    # the CLI's specs are the Python module's, byte for byte (same base folder)
    py = axcal.study_plan(tmp_path / "study.toml", shards=3)
    assert [s.to_json() for s in py] == [(tmp_path / "specs" / f"shard-{i}-of-3.json").read_text() for i in range(3)]
    # and a part the CLI wrote merges with parts Python ran
    cli_part = axcal.StudyPart.from_json((tmp_path / "parts" / "partials-1-of-3.json").read_text())
    assert axcal.study_merge([axcal.run_shard(py[0]), cli_part, axcal.run_shard(py[2])]).csv == single.csv


def test_bad_specs_refused(tmp_path: Path):
    with pytest.raises(axcal.OptionsError, match="shards 0"):
        axcal.study_plan(SMALL, shards=0)
    with pytest.raises(axcal.InputError, match="shard spec"):
        axcal.StudySpec.from_json('{"format": "axcal-study-shard"}')
    good = axcal.study_plan(SMALL, shards=2)[1].to_json()
    with pytest.raises(axcal.InputError, match="shard 2/2"):
        axcal.StudySpec.from_json(good.replace('"shard": [1, 2]', '"shard": [2, 2]'))
    with pytest.raises(axcal.InputError, match="not a shard spec"):
        axcal.StudySpec.from_json(good.replace("axcal-study-shard", "axcal-study-partials"))


# --------------------------------------------------------------------------- executors


class ReverseExecutor(cf.Executor):
    """Runs nothing until all `n` shards are submitted, then completes them last first."""

    def __init__(self, n: int) -> None:
        self.n, self.jobs, self.lock = n, [], threading.Lock()

    def submit(self, fn, *args, **kwargs):
        f: cf.Future = cf.Future()
        with self.lock:
            self.jobs.append((f, fn, args, kwargs))
            if len(self.jobs) == self.n:
                threading.Thread(target=self._go, daemon=True).start()
        return f

    def _go(self):
        for f, fn, args, kwargs in reversed(self.jobs):
            f.set_result(fn(*args, **kwargs))


class FlakyExecutor(cf.Executor):
    """Wraps an executor; the first attempt at shard `bad` fails (raises, or kills its process)."""

    def __init__(self, inner, marker: Path, bad: int, kill: bool) -> None:
        self.inner, self.marker, self.bad, self.kill = inner, str(marker), bad, kill

    def submit(self, fn, *args, **kwargs):
        return self.inner.submit(fail_once, self.marker, self.bad, self.kill, fn, *args, **kwargs)


def fail_once(marker: str, bad: int, kill: bool, fn, spec, *args):
    if spec.shard[0] == bad and not os.path.exists(marker):
        open(marker, "w").close()
        if kill:
            os._exit(3)  # the worker process dies mid-shard
        raise RuntimeError("injected failure")
    return fn(spec, *args)


def test_process_pool_and_reverse_order_match_single(single):
    seen = []
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        got = axcal.study(SMALL, executor=ex, shards=5, threads=1, progress=lambda d, t: seen.append((d, t)))
    assert got.csv == single.csv
    total = 2 * SMALL["trials"]
    assert len(seen) == 5 and seen[-1] == (total, total) and [d for d, _ in seen] == sorted(d for d, _ in seen)
    order = []
    ex = ReverseExecutor(4)
    got = axcal.study(SMALL, executor=ex, shards=4, progress=lambda d, t: order.append(d))
    assert got.csv == single.csv
    specs = axcal.study_plan(SMALL, shards=4)
    assert order == list(np.cumsum([s.trials for s in reversed(specs)]))


def test_failed_shard_retried_same_bits(single, tmp_path: Path):
    with cf.ThreadPoolExecutor(2) as inner:
        got = axcal.study(SMALL, executor=FlakyExecutor(inner, tmp_path / "failed", 2, kill=False), shards=4)
    assert (tmp_path / "failed").exists() and got.csv == single.csv
    # retries exhausted: the shard is named
    with cf.ThreadPoolExecutor(2) as inner:
        with pytest.raises(RuntimeError, match="shard 1/4 failed 1 time"):
            axcal.study(SMALL, executor=FlakyExecutor(inner, tmp_path / "again", 1, kill=False), shards=4, retries=0)


def test_dask_local_cluster_matches_single(single, tmp_path: Path):
    import distributed  # .ci/run installs it (pinned): absent, this test fails
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            ex = client.get_executor()
            assert axcal.study(SMALL, executor=ex, shards=6, threads=1).csv == single.csv
            # a worker process killed mid-shard: Dask (or study's retry) runs it again
            flaky = FlakyExecutor(ex, tmp_path / "killed", 3, kill=True)
            assert axcal.study(SMALL, executor=flaky, shards=6, threads=1).csv == single.csv
            assert (tmp_path / "killed").exists()
            # run_shard over client.map (the recipe without the executor adaptor)
            specs = axcal.study_plan(SMALL, shards=3)
            parts = client.gather(client.map(axcal.run_shard, specs, pure=False))
            assert axcal.study_merge(parts[::-1]).csv == single.csv


def test_ray_recipe(single, tmp_path: Path):
    import ray  # .ci/run installs it (pinned): absent, this test fails

    (tmp_path / "study.toml").write_text(SMALL_TOML)
    code = recipe("ray").replace('STUDY = "big.toml"', f"STUDY = {str(tmp_path / 'study.toml')!r}")
    code = code.replace("ray.init()", "ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)")
    assert "big.toml" not in code and "num_cpus=2" in code
    ns: dict = {}
    try:
        exec(compile(code, "docs/studies.md (ray recipe)", "exec"), ns)
    finally:
        ray.shutdown()
    assert axcal.study_merge(ns["parts"]).csv == single.csv and ns["table"].csv == single.csv


def test_slurm_recipe_by_shell_loop(single, tmp_path: Path):
    """The array job's script, run once per array index by a shell loop
    (no Slurm here), between the plan and merge commands the text gives."""
    script = recipe("slurm")
    lo, hi = map(int, re.search(r"#SBATCH --array=(\d+)-(\d+)", script).groups())
    text = (ROOT / "docs" / "studies.md").read_text()
    plan = re.search(r"`(axcal study plan --config big.toml [^`]+)`", text).group(1)
    merge = re.search(r"`(axcal study merge parts --out results)`", text).group(1)
    (tmp_path / "job.sh").write_text(script)
    (tmp_path / "big.toml").write_text(SMALL_TOML)
    loop = f"""set -euo pipefail
export PATH={BIN.parent}:$PATH
{plan}
for i in $(seq {hi} -1 {lo}); do
  SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_COUNT={hi - lo + 1} SLURM_CPUS_PER_TASK=1 bash job.sh
done
{merge}
"""
    p = subprocess.run(["bash", "-c", loop], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert len(list((tmp_path / "parts").iterdir())) == hi - lo + 1
    assert (tmp_path / "results" / "study.csv").read_text() == single.csv


def test_adaptive_trials_python_cli_and_one_shard_agree(tmp_path: Path):
    """trials = "auto": the Python module, the CLI (--trials auto --tolerance) and a
    one-shard spec give the same table; the count used is each row's `trials`
    (whole runs of 100, at least 10 runs); a many-shard plan is refused."""
    cfg = {**SMALL, "trials": "auto", "tolerance": "1 significant digit", "max_trials": 3000}
    py = axcal.study(cfg)
    rows = py.to_numpy()
    assert all(1000 <= t <= 3000 and t % 100 == 0 for t in rows["trials"])
    (tmp_path / "study.toml").write_text(SMALL_TOML)
    cli("study", "--config", str(tmp_path / "study.toml"), "--out", str(tmp_path / "out"), "--trials", "auto", "--tolerance", "1 significant digit", "--threads", "1")
    # the CLI's default cap is limits' 1e6 trials; this study stops long before it
    assert (tmp_path / "out" / "study.csv").read_text() == axcal.study({k: v for k, v in cfg.items() if k != "max_trials"}).csv
    (spec,) = axcal.study_plan(cfg, shards=1)
    assert axcal.study_merge([axcal.run_shard(spec)]).csv == py.csv
    with pytest.raises(axcal.OptionsError, match="runs in rounds"):
        axcal.study_plan(cfg, shards=2)
    with pytest.raises(axcal.InputError, match="needs a tolerance"):
        axcal.study({**SMALL, "trials": "auto"})


ADAPTIVE = {**SMALL, "estimators": ["chain"], "trials": "auto", "tolerance": "1 significant digit", "max_trials": 3000}


@pytest.fixture(scope="module")
def adaptive_single() -> axcal.StudyResult:
    return axcal.study(ADAPTIVE)


def test_adaptive_study_over_executors_matches_single(adaptive_single, tmp_path: Path):
    """trials = "auto" over executors (#27 item 3): rounds planned from the completed
    parts give the single-process table byte for byte with a process pool, with shards
    completed last first, with a failing shard retried, and with any shard count."""
    rows = adaptive_single.to_numpy()
    assert all(1000 <= t <= 3000 and t % 100 == 0 for t in rows["trials"])
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        assert axcal.study(ADAPTIVE, executor=ex, shards=5, threads=1).csv == adaptive_single.csv
    assert axcal.study(ADAPTIVE, executor=RoundReverse(), shards=7).csv == adaptive_single.csv
    with cf.ThreadPoolExecutor(2) as inner:
        got = axcal.study(ADAPTIVE, executor=FlakyExecutor(inner, tmp_path / "failed", 1, kill=False), shards=3)
    assert (tmp_path / "failed").exists() and got.csv == adaptive_single.csv
    # the driver by hand (what a Ray or batch user writes): parts in any order, any shard count
    (one,) = axcal.study_plan(ADAPTIVE, shards=1)
    assert one.adaptive and one.trials == 0
    parts: list = []
    rounds = 0
    while True:
        specs = axcal.study_round(one, parts, 1 + rounds % 4)
        if not specs:
            break
        assert all(s.adaptive and s.trials > 0 for s in specs)
        rounds += 1
        # pickled (as any executor moves them) and run last first
        parts += [axcal.run_shard(pickle.loads(pickle.dumps(s))) for s in reversed(specs)]
        random.Random(rounds).shuffle(parts)
    assert rounds >= 2
    assert axcal.study_merge(parts).csv == adaptive_single.csv
    # a round cut short is refused by merge, a round spec by the CLI's study run
    with pytest.raises(axcal.OptionsError, match="adaptive rule stops"):
        axcal.study_merge(parts[:-1])
    spec_file = tmp_path / "round.json"
    spec_file.write_text(axcal.study_round(one, [], 2)[0].to_json())
    p = subprocess.run([str(BIN), "study", "run", str(spec_file), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert p.returncode == 2 and "one round of an adaptive study" in p.stderr
    # a fixed-count study has no rounds
    (fixed,) = axcal.study_plan(SMALL, shards=1)
    with pytest.raises(axcal.OptionsError, match="trial count"):
        axcal.study_round(fixed, [], 2)


def test_adaptive_recipe(adaptive_single):
    ns: dict = {"config": ADAPTIVE}
    exec(compile(recipe("adaptive"), "docs/studies.md (adaptive recipe)", "exec"), ns)
    assert ns["table"].csv == adaptive_single.csv


def test_adaptive_study_on_dask_matches_single(adaptive_single):
    import distributed  # .ci/run installs it (pinned): absent, this test fails
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert axcal.study(ADAPTIVE, executor=client.get_executor(), shards=4, threads=1).csv == adaptive_single.csv


class RoundReverse(cf.Executor):
    """Completes each batch of submissions last first (a round's shards, whatever their count)."""

    def __init__(self) -> None:
        self.pending: list = []
        self.lock = threading.Lock()

    def submit(self, fn, *args, **kwargs):
        f: cf.Future = cf.Future()
        with self.lock:
            self.pending.append((f, fn, args, kwargs))
        # run_specs submits a whole round, then waits: complete what is queued, last first
        threading.Timer(0.05, self._flush).start()
        return f

    def _flush(self):
        with self.lock:
            jobs, self.pending = self.pending, []
        for f, fn, args, kwargs in reversed(jobs):
            f.set_result(fn(*args, **kwargs))


def test_dataset_with_approach_columns_pickles_them(tmp_path):
    # dir1..dirN (approach signs, #21) travel with a pickled dataset: before the
    # one writer (formats::write_measurements_exact) the pickled text dropped them.
    r = axcal.Robot.from_toml(FIX / "example-readings" / "robot.toml")
    lines = (FIX / "example-readings" / "measurements.csv").read_text().splitlines()
    head = next(i for i, l in enumerate(lines) if l and not l.startswith("#"))
    n = sum(1 for c in lines[head].split(",") if c.startswith("q"))
    sign = {}
    out = []
    for i, l in enumerate(lines):
        if i < head or not l or l.startswith("#"):
            out.append(l)
        elif i == head:
            out.append(l + "".join(f",dir{k}" for k in range(1, n + 1)))
        else:
            pose = l.split(",")[0]
            s = sign.setdefault(pose, 1 if len(sign) % 2 else -1)
            out.append(l + f",{s}" * n)
    f = tmp_path / "m.csv"
    f.write_text("\n".join(out) + "\n")
    d = axcal.Dataset.from_csv(f, r)
    assert ",dir1" in d.to_csv()
    d2 = roundtrip(d)
    assert d2 == d and d2.to_csv() == d.to_csv()
