"""Studies that travel (#27): pickled states, shard specs, executors.

Every object pickles as the bytes of a file format axcal already reads (the
robot file, the measurement file, the result file, the shard spec and
partials files), so what a worker unpickles passes the same checks as a file.
"""

from __future__ import annotations

import concurrent.futures as _cf
import csv as _csv
import io as _io
import math as _math
import sys as _sys
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from . import _axcal

# --------------------------------------------------------------------------- pickled states


def robot_state(robot: Any) -> tuple:
    return (robot._native.to_toml(), _axcal._robot_source(robot._native))


def restore_robot(toml_text: str, source: str) -> Any:
    from . import Robot

    return Robot._wrap(_axcal.Robot.from_toml_str(toml_text, source))


def _columns_text(d: Any) -> str:
    """The dataset's columns as measurement-file text, every number in shortest
    round-trip form (``repr``), empty where a σ is NaN."""
    out = _io.StringIO()
    w = _csv.writer(out, lineterminator="\n")
    nq = 0 if d._readings is None else d._readings.shape[1]
    head = ["pose", "joint", "target", "x", "y", "z"] + [f"q{k + 1}" for k in range(nq)]
    if d._sigma is not None:
        head.append("sigma")
    if d._sweep is not None:
        head.append("sweep")
    w.writerow(head)
    for i in range(len(d)):
        row = [d._pose[i], int(d._joint[i]), d._target[i]] + [repr(float(v)) for v in d._points[i]]
        if nq:
            row += [repr(float(v)) for v in d._readings[i]]
        if d._sigma is not None:
            s = float(d._sigma[i])
            row.append("" if _math.isnan(s) else repr(s))
        if d._sweep is not None:
            row.append(d._sweep[i])
        w.writerow(row)
    return out.getvalue()


def dataset_state(d: Any) -> tuple:
    robot = getattr(d, "_robot_ref", None)
    native = None if robot is None else d._native.get(id(robot._native))
    return (_columns_text(d), d._source, robot, None if native is None else _axcal._dataset_state(native))


def restore_dataset(text: str, source: str, robot: Any, native_state: Optional[tuple]) -> Any:
    from . import Dataset

    rows = list(_csv.reader(_io.StringIO(text)))
    head, body = rows[0], rows[1:]
    col = {h: i for i, h in enumerate(head)}
    qs = [col[h] for h in head if h.startswith("q")]
    n = len(body)
    d = Dataset.__new__(Dataset)
    d._points = np.array([[float(r[col[c]]) for c in ("x", "y", "z")] for r in body], dtype=float).reshape(n, 3)
    d._pose = np.array([r[col["pose"]] for r in body], dtype=object)
    d._joint = np.array([int(r[col["joint"]]) for r in body], dtype=np.int64)
    d._target = np.array([r[col["target"]] for r in body], dtype=object)
    d._readings = np.array([[float(r[i]) for i in qs] for r in body], dtype=float).reshape(n, len(qs)) if qs else None
    d._sigma = np.array([float(r[col["sigma"]]) if r[col["sigma"]] else float("nan") for r in body], dtype=float) if "sigma" in col else None
    d._sweep = np.array([r[col["sweep"]] for r in body], dtype=object) if "sweep" in col else None
    d._source = source
    d._native = {}
    if robot is not None:
        d._robot_ref = robot
        if native_state is not None:
            t, header, lines = native_state
            d._native[id(robot._native)] = _axcal._dataset_restore(t, source, header, lines, robot._native)
    return d


def dataset_eq(a: Any, b: Any) -> bool:
    def same(x: Any, y: Any) -> bool:
        if x is None or y is None:
            return x is None and y is None
        if x.dtype == object or y.dtype == object:
            return x.shape == y.shape and bool(np.all(x == y))
        return bool(np.array_equal(x, y, equal_nan=True))

    return (
        a._source == b._source
        and all(same(getattr(a, k), getattr(b, k)) for k in ("_points", "_pose", "_joint", "_target", "_readings", "_sigma", "_sweep"))
        and (getattr(a, "_robot_ref", None) == getattr(b, "_robot_ref", None))
    )


def calibration_state(c: Any) -> tuple:
    return (_axcal._calibration_state(c._native), c._robot)


def restore_calibration(state: tuple, robot: Any) -> Any:
    from . import Calibration, _bind

    json_text, cov = state
    return _bind(Calibration(_axcal._calibration_restore(json_text, cov, robot._native)), robot)


def calibration_eq(a: Any, b: Any) -> bool:
    ca, cb = a.covariance, b.covariance
    same_cov = (ca is None and cb is None) or (ca is not None and cb is not None and np.array_equal(ca, cb, equal_nan=True))
    return a.to_json() == b.to_json() and same_cov and a.parameter_names == b.parameter_names and a._robot == b._robot


# --------------------------------------------------------------------------- studies over executors


class _Bar:
    """One progress line on stderr over completed shards (a terminal only)."""

    def __init__(self, shards: int, trials: int, show: bool) -> None:
        self.shards, self.trials, self.show = shards, trials, show

    def update(self, shards: int, trials: int) -> None:
        if not self.show:
            return
        width = 30
        full = width * shards // max(self.shards, 1)
        _sys.stderr.write(f"\r[{'#' * full}{'.' * (width - full)}] {shards}/{self.shards} shards, {trials}/{self.trials} trials")
        if shards == self.shards:
            _sys.stderr.write("\n")
        _sys.stderr.flush()


def run_specs(
    specs: Sequence[Any],
    executor: Any,
    *,
    retries: int = 2,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
    bar: Optional[bool] = None,
) -> List[Any]:
    """Runs every shard spec on ``executor`` (anything with ``submit`` returning a
    ``concurrent.futures.Future``), resubmitting a shard that fails up to ``retries``
    times; returns the parts in spec order."""
    total_trials = sum(s.trials for s in specs)
    show = bar if bar is not None else (progress is None and _sys.stderr.isatty())
    pbar = _Bar(len(specs), total_trials, show)
    attempts: Dict[int, int] = {}
    parts: List[Any] = [None] * len(specs)

    from . import run_shard  # a Python function (Ray's remote takes no builtin), pickled by name

    def submit(i: int) -> Any:
        attempts[i] = attempts.get(i, 0) + 1
        fut = executor.submit(run_shard, specs[i], threads) if threads is not None else executor.submit(run_shard, specs[i])
        index[fut] = i
        return fut

    index: Dict[Any, int] = {}
    pending = {submit(i) for i in range(len(specs))}
    done_shards = done_trials = 0
    while pending:
        finished, pending = _cf.wait(pending, return_when=_cf.FIRST_COMPLETED)
        for fut in finished:
            i = index.pop(fut)
            try:
                part = fut.result()
            except Exception as e:  # a worker lost, a shard killed: run it again
                if isinstance(e, _cf.BrokenExecutor) or attempts[i] > retries:
                    for f in pending:
                        f.cancel()
                    raise RuntimeError(
                        f"study: shard {specs[i].shard[0]}/{specs[i].shard[1]} failed {attempts[i]} time(s): {type(e).__name__}: {e}"
                    ) from e
                pending.add(submit(i))
                continue
            if not isinstance(part, _axcal.StudyPart) or part.shard != specs[i].shard:
                raise RuntimeError(f"study: shard {specs[i].shard[0]}/{specs[i].shard[1]} returned {part!r}, not its StudyPart")
            parts[i] = part
            done_shards += 1
            done_trials += specs[i].trials
            pbar.update(done_shards, done_trials)
            if progress is not None:
                progress(done_trials, total_trials)
    return parts
