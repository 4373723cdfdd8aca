"""axcal: geometric calibration of serial robots from laser-tracker data.

numpy in, numpy out; the Rust engine underneath (the same code, checks and
output formats as the ``axcal`` command line; the GIL is released during
every computation)::

    import axcal
    robot = axcal.Robot.from_toml("fixtures/example/robot.toml")
    data = axcal.Dataset.from_csv("fixtures/example/measurements.csv", robot)
    cal = axcal.identify(robot, data, method="chain")
    cal.axes_direction          # (n, 3) unit vectors, tracker frame
    cal.axes_direction_std_urad # (n,) 1-sigma
    open("result.json", "w").write(cal.to_json())   # exactly `axcal identify --out`

Units are the robot file's: ``length_unit`` for lengths, degrees for
revolute joint values and DH angles. Bad input raises :class:`InputError`
with ``.file``, ``.line`` and the message the CLI prints.
"""

from __future__ import annotations

import csv as _csv
import io as _io
import json as _json
import math as _math
import os as _os
import warnings as _warnings
from pathlib import Path as _Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union, overload

import numpy as np

from . import _axcal, _distributed
from ._errors import AxcalError, CalibrationError, FileError, InputError, OptionsError
from ._iso import IsoEvaluation, IsoModel, IsoPlan, iso9283_evaluate, iso9283_plan

__version__: str = _axcal.__version__

__all__ = [
    "Robot",
    "Dataset",
    "Calibration",
    "Verification",
    "Simulation",
    "StudyPart",
    "StudyResult",
    "StudySpec",
    "study_plan",
    "run_shard",
    "identify",
    "simulate",
    "plan",
    "Plan",
    "iso9283_plan",
    "iso9283_evaluate",
    "IsoPlan",
    "IsoModel",
    "IsoEvaluation",
    "study",
    "study_merge",
    "study_round",
    "presets",
    "AxcalError",
    "InputError",
    "OptionsError",
    "FileError",
    "CalibrationError",
]

PathLike = Union[str, "_os.PathLike[str]"]
ArrayLike = Any


# --------------------------------------------------------------------------- robot


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if _math.isnan(f):
            return "nan"
        if _math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return _json.dumps(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise OptionsError(f"robot: cannot write {type(v).__name__} value {v!r} to the robot file")


def _robot_toml(fields: Mapping[str, Any]) -> str:
    """The robot file text for keyword values: scalars and lists as keys, a
    dict as a [table], a list of dicts as [[tables]] (so any section the
    robot file has, today's or a later one's, passes through unchanged)."""
    top, tables = [], []
    for key, v in fields.items():
        if v is None:
            continue
        if isinstance(v, Mapping):
            tables.append(f"\n[{key}]\n" + "".join(f"{k} = {_toml_value(x)}\n" for k, x in v.items() if x is not None))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, Mapping) for x in v):
            for row in v:
                tables.append(f"\n[[{key}]]\n" + "".join(f"{k} = {_toml_value(x)}\n" for k, x in row.items() if x is not None))
        else:
            top.append(f"{key} = {_toml_value(v)}\n")
    return "".join(top) + "".join(tables)


def _floats(x: Any, what: str) -> np.ndarray:
    """``x`` as a float array, or :class:`OptionsError` naming ``what``: values that are not
    real numbers (text, complex, nested of unequal length) are refused, not cast."""
    try:
        a = np.asarray(x)
    except (ValueError, TypeError) as e:
        raise OptionsError(f"{what}: not an array of numbers ({e})") from None
    if np.iscomplexobj(a):
        raise OptionsError(f"{what}: complex values; give real numbers")
    try:
        return np.asarray(a, dtype=float)
    except (ValueError, TypeError, OverflowError) as e:
        raise OptionsError(f"{what}: not an array of numbers ({str(e)[:80]})") from None


def _nominal_rows(nominal: Any) -> Optional[List[Dict[str, float]]]:
    if nominal is None:
        return None
    if isinstance(nominal, (list, tuple)) and nominal and all(isinstance(r, Mapping) for r in nominal):
        return [dict(r) for r in nominal]
    a = _floats(nominal, "nominal")
    if a.ndim != 2 or a.shape[1] not in (4, 5):
        raise OptionsError(f"nominal: expected rows [theta, d, a, alpha] or [theta, d, a, alpha, beta], got shape {a.shape}")
    rows = []
    for r in a:
        row = {"theta": float(r[0]), "d": float(r[1]), "a": float(r[2]), "alpha": float(r[3])}
        if a.shape[1] == 5 and not _math.isnan(r[4]):
            row["beta"] = float(r[4])
        rows.append(row)
    return rows


class Robot:
    """A robot: joints, units, home, tracker model, nominal DH, couplings.

    ``Robot(joints=["R"] * 6, length_unit="mm", home_q=[...], tracker={"sigma_range": 0.01,
    "sigma_angle_urad": 2.5}, nominal=[[theta, d, a, alpha], ...], coupling=[{"joint": 3,
    "with": 2, "factor": 1.0}], **more_sections)`` takes the robot file's fields as Python
    values (any further section of the file passes through by name); they are written as
    robot-file text and checked by the file reader, so the errors are the file's.
    """

    _native: Any

    def __init__(
        self,
        joints: Sequence[str],
        *,
        name: str = "",
        length_unit: str = "mm",
        home_q: Optional[ArrayLike] = None,
        tracker: Optional[Mapping[str, Any]] = None,
        nominal: Optional[ArrayLike] = None,
        coupling: Optional[Sequence[Mapping[str, Any]]] = None,
        **sections: Any,
    ) -> None:
        fields: Dict[str, Any] = {"name": name, "length_unit": length_unit, "joints": list(joints)}
        if home_q is not None:
            h = _floats(home_q, "home_q")
            if h.ndim != 1:
                raise OptionsError(f"home_q: expected one value per joint, got shape {h.shape}")
            fields["home_q"] = h.tolist()
        fields["tracker"] = dict(tracker) if tracker is not None else None
        fields["coupling"] = [dict(c) for c in coupling] if coupling else None
        fields.update(sections)
        fields["nominal"] = _nominal_rows(nominal)
        self._native = _axcal.Robot.from_toml_str(_robot_toml(fields), "<Robot(...)>")

    @classmethod
    def _wrap(cls, native: Any) -> "Robot":
        r = cls.__new__(cls)
        r._native = native
        return r

    @classmethod
    def from_toml(cls, path: PathLike) -> "Robot":
        """Reads a robot file (TOML, docs/formats.md)."""
        return cls._wrap(_axcal.Robot.from_toml(_os.fspath(path)))

    @classmethod
    def preset(cls, name: str) -> "Robot":
        """A built-in robot with a nominal model: ``industrial6``, ``ur-like``, ``scara``."""
        return cls._wrap(_axcal.Robot.preset(name))

    def to_toml(self) -> str:
        """The robot file text."""
        return self._native.to_toml()

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def length_unit(self) -> str:
        """``"mm"`` or ``"m"``: the unit of every length in and out."""
        return self._native.length_unit

    @property
    def joints(self) -> List[str]:
        """``"R"`` / ``"P"`` per joint, base to tip."""
        return list(self._native.joints)

    @property
    def home_q(self) -> np.ndarray:
        """Controller readings at home (degrees / length unit)."""
        return np.array(self._native.home_q, dtype=float)

    @property
    def nominal(self) -> Optional[np.ndarray]:
        """Nominal standard DH, (n, 5): theta, d, a, alpha, beta (NaN where none); degrees / length unit."""
        rows = self._native.nominal
        return None if rows is None else np.array(rows, dtype=float).reshape(-1, 5)

    def __reduce__(self) -> Any:
        # the robot file's text (as ``to_toml()``) and its source label
        return (_distributed.restore_robot, _distributed.robot_state(self))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Robot) and self.to_toml() == other.to_toml()

    def __hash__(self) -> int:
        return hash(self.to_toml())

    def __repr__(self) -> str:
        return repr(self._native)


def _robot(r: Union[Robot, PathLike]) -> Robot:
    return r if isinstance(r, Robot) else Robot.from_toml(r)


# --------------------------------------------------------------------------- dataset


class Dataset:
    """Tracker measurements: one row per measured point (the measurement file's rows).

    ``Dataset(points=(N, 3), pose=N ids, joint=N ints (0 = free pose), target=N names,
    readings=None or (N, n), sigma=None or N, sweep=None or N labels, robot=None)``, in the
    robot's units (degrees for revolute readings). The columns are checked by the
    measurement-file reader, as rows 0..N-1 on lines 2..N+1 of a file named ``<arrays>``:
    a bad value raises :class:`InputError` with ``.line`` and ``.row``. Without ``robot``
    the check happens when the data meet one (``identify``, ``verify``).
    """

    def __init__(
        self,
        points: ArrayLike,
        pose: Sequence[Any],
        joint: ArrayLike,
        target: Sequence[Any],
        readings: Optional[ArrayLike] = None,
        sigma: Optional[ArrayLike] = None,
        *,
        sweep: Optional[Sequence[Any]] = None,
        robot: Optional[Robot] = None,
    ) -> None:
        pts = _floats(points, "points")
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise OptionsError(f"points: expected an (N, 3) array, got shape {pts.shape}")
        n = pts.shape[0]
        j = np.asarray(joint)
        if j.shape != (n,) or not (np.issubdtype(j.dtype, np.integer) or (np.issubdtype(j.dtype, np.floating) and np.all(np.isfinite(j)) and np.all(np.abs(j) < 2**31) and np.all(j == np.round(j)))):
            raise OptionsError(f"joint: expected {n} integers (1-based joint, 0 = free pose), got {j.dtype} of shape {j.shape}")
        self._points = pts
        self._pose = np.array([str(p) for p in pose], dtype=object)
        self._joint = j.astype(np.int64)
        self._target = np.array([str(t) for t in target], dtype=object)
        self._readings = None if readings is None else _floats(readings, "readings")
        if self._readings is not None and (self._readings.ndim != 2 or self._readings.shape[0] != n):
            raise OptionsError(f"readings: expected an (N, n) array with N = {n}, got shape {self._readings.shape}")
        self._sigma = None if sigma is None else _floats(sigma, "sigma")
        if self._sigma is not None and self._sigma.shape != (n,):
            raise OptionsError(f"sigma: expected {n} values (one per point), got shape {self._sigma.shape}")
        self._sweep = None if sweep is None else np.array([str(s) for s in sweep], dtype=object)
        self._native: Dict[int, Any] = {}
        self._source = "<arrays>"
        if robot is not None:
            self._for(robot)

    @classmethod
    def _from_native(cls, native: Any, robot: Robot) -> "Dataset":
        pose, joint, sweep, target, pts, q, sigma, _line = native.rows()
        n = len(pose)
        d = cls.__new__(cls)
        d._points = np.array(pts, dtype=float).reshape(n, 3)
        d._pose = np.array(pose, dtype=object)
        d._joint = np.array(joint, dtype=np.int64)
        d._target = np.array(target, dtype=object)
        d._readings = None if q is None else np.array(q, dtype=float).reshape(n, -1)
        s = np.array(sigma, dtype=float)
        d._sigma = None if np.all(np.isnan(s)) else s
        labels = np.array(sweep, dtype=object)
        d._sweep = labels if any(lab not in ("", str(jj)) for lab, jj in zip(sweep, joint)) else None
        d._native = {id(robot._native): native}
        d._robot_ref = robot
        d._source = native.source
        return d

    @classmethod
    def from_csv(cls, path: PathLike, robot: Robot) -> "Dataset":
        """Reads a measurement file (CSV, docs/formats.md) against ``robot``."""
        return cls._from_native(_axcal.Dataset.from_csv(_os.fspath(path), robot._native), robot)

    @classmethod
    def from_file(
        cls,
        path: PathLike,
        robot: Robot,
        format: Optional[str] = None,
        columns: Union[None, str, Mapping[str, str]] = None,
        *,
        delimiter: Optional[str] = None,
        decimal_comma: bool = False,
        length_unit: Optional[str] = None,
        angle_unit: str = "deg",
        poses: Optional[PathLike] = None,
        sa_pose: str = "group",
        sa_target: Optional[str] = None,
        sa_split: Optional[str] = None,
    ) -> "Dataset":
        """Reads a tracker points file through the importers, as ``axcal identify`` does with
        the same options (docs/formats.md "Importers"): ``format`` ``"axcal"`` (the native
        CSV), ``"sa"`` (SpatialAnalyzer ASCII export) or ``"delimited"`` (any delimited file,
        with ``columns``), None to sniff; ``columns`` as ``"pose=Point,x=X,..."`` or a dict
        ``{"pose": "Point", "x": "X", ...}`` (fields pose, joint, sweep, target, x, y, z,
        sigma, q1..qN); ``delimiter`` ``","``, ``";"``, ``"tab"``, ``"space"`` (None:
        sniffed); ``decimal_comma``; ``length_unit`` of the file (``"mm"``, ``"m"``,
        ``"in"``; None: the robot's); ``angle_unit`` of revolute values (``"deg"``,
        ``"rad"``); ``poses``: a controller joint log joined by pose id; ``sa_pose``:
        ``"group"`` or ``"target"``; for SA exports with one name per point ``sa_target`` (the
        SMR's name) or ``sa_split`` (one character cutting each name into pose and target).
        Errors name the source file and line."""
        if columns is not None and not isinstance(columns, str):
            columns = ",".join(f"{k}={v}" for k, v in columns.items())
        native = _axcal.Dataset.from_file(
            _os.fspath(path),
            robot._native,
            format,
            columns,
            delimiter,
            bool(decimal_comma),
            length_unit,
            angle_unit,
            None if poses is None else _os.fspath(poses),
            sa_pose,
            sa_target,
            sa_split,
        )
        return cls._from_native(native, robot)

    @classmethod
    def from_pandas(cls, df: Any, robot: Optional[Robot] = None) -> "Dataset":
        """From a pandas DataFrame with the measurement file's columns (case-insensitive):
        pose, joint, target, x, y, z, optional q1..qN, sigma, sweep."""
        cols = {str(c).strip().lower(): c for c in df.columns}
        for req in ("pose", "joint", "target", "x", "y", "z"):
            if req not in cols:
                raise InputError(
                    f"<DataFrame>: missing column '{req}' (need pose, joint, target, x, y, z)", "<DataFrame>", None, f"missing column '{req}'"
                )
        qk = sorted((int(k[1:]), c) for k, c in cols.items() if k.startswith("q") and k[1:].isdigit())
        readings = df[[c for _, c in qk]].to_numpy(dtype=float) if qk else None
        return cls(
            points=df[[cols["x"], cols["y"], cols["z"]]].to_numpy(dtype=float),
            pose=df[cols["pose"]].astype(str).tolist(),
            joint=df[cols["joint"]].to_numpy(),
            target=df[cols["target"]].astype(str).tolist(),
            readings=readings,
            sigma=df[cols["sigma"]].to_numpy(dtype=float) if "sigma" in cols else None,
            sweep=df[cols["sweep"]].astype(str).tolist() if "sweep" in cols else None,
            robot=robot,
        )

    def _for(self, robot: Robot) -> Any:
        key = id(robot._native)
        nat = self._native.get(key)
        if nat is None:
            nat = _axcal.Dataset.from_columns(
                robot._native,
                self._pose.tolist(),
                self._joint.tolist(),
                self._target.tolist(),
                self._points.tolist(),
                None if self._readings is None else self._readings.tolist(),
                None if self._sigma is None else self._sigma.tolist(),
                None if self._sweep is None else self._sweep.tolist(),
                self._source,
            )
            self._native[key] = nat
            self._robot_ref = robot
        return nat

    @property
    def points(self) -> np.ndarray:
        """(N, 3) measured positions, tracker frame, length unit."""
        return self._points

    @property
    def pose(self) -> np.ndarray:
        return self._pose

    @property
    def joint(self) -> np.ndarray:
        return self._joint

    @property
    def target(self) -> np.ndarray:
        return self._target

    @property
    def readings(self) -> Optional[np.ndarray]:
        """(N, n) joint readings (degrees / length unit), or None."""
        return self._readings

    @property
    def sigma(self) -> Optional[np.ndarray]:
        """(N,) per-point 1-sigma (NaN where none), or None."""
        return self._sigma

    @property
    def sweep(self) -> Optional[np.ndarray]:
        return self._sweep

    def __reduce__(self) -> Any:
        # the columns as measurement-file text (shortest round-trip numbers), the source, the
        # robot it is bound to and the native state (its rows' lines in the file it was read from)
        return (_distributed.restore_dataset, _distributed.dataset_state(self))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Dataset) and _distributed.dataset_eq(self, other)

    __hash__ = None  # type: ignore[assignment]

    def __len__(self) -> int:
        return int(self._points.shape[0])

    def to_csv(self, robot: Optional[Robot] = None) -> str:
        """The measurement file text (as ``axcal simulate`` writes it)."""
        r = robot or getattr(self, "_robot_ref", None)
        if r is None:
            raise OptionsError("to_csv needs the robot (its units and joint count)")
        return self._for(r).to_csv()

    def to_pandas(self) -> Any:
        """A pandas DataFrame with the measurement file's columns (needs pandas)."""
        pd = _pandas()
        cols: Dict[str, Any] = {"pose": self._pose, "joint": self._joint}
        if self._sweep is not None:
            cols["sweep"] = self._sweep
        cols.update({"target": self._target, "x": self._points[:, 0], "y": self._points[:, 1], "z": self._points[:, 2]})
        if self._readings is not None:
            for k in range(self._readings.shape[1]):
                cols[f"q{k + 1}"] = self._readings[:, k]
        if self._sigma is not None:
            cols["sigma"] = self._sigma
        return pd.DataFrame(cols)

    def __repr__(self) -> str:
        return f"Dataset({len(self)} points, {len(set(self._pose.tolist()))} poses, readings={self._readings is not None}, source={self._source!r})"


def _pandas() -> Any:
    try:
        import pandas as pd  # noqa: PLC0415
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("this needs pandas (pip install pandas); axcal itself does not") from e
    return pd


# --------------------------------------------------------------------------- results


_DH_FIELDS = ["joint", "theta", "d", "a", "alpha", "beta", "parallel", "theta_std", "d_std", "a_std", "alpha_std", "beta_std"]


def _dh_table(rows: List[Dict[str, Any]]) -> np.ndarray:
    dt = np.dtype([(f, np.int64 if f == "joint" else (np.bool_ if f == "parallel" else float)) for f in _DH_FIELDS])
    out = np.zeros(len(rows), dtype=dt)
    nan = float("nan")
    for i, r in enumerate(rows):
        sd = r.get("std") or {}
        out[i] = (
            r["joint"], r["theta"], r["d"], r["a"], r["alpha"], r.get("beta", nan), bool(r.get("parallel", False)),
            sd.get("theta", nan), sd.get("d", nan), sd.get("a", nan), sd.get("alpha", nan), sd.get("beta", nan) if sd.get("beta") is not None else nan,
        )  # fmt: skip
    return out


def _nan(v: Optional[float]) -> float:
    return float("nan") if v is None else float(v)


class Verification:
    """Errors of a model on held-out poses (as ``axcal verify``), length unit.

    ``after``/``before``: per point distance under the calibrated / the registered nominal
    model (NaN where the robot has no nominal model); ``after_stats``/``before_stats``:
    count, mean, rms, p95, max.
    """

    def __init__(self, raw: Tuple[Any, ...]) -> None:
        pose, target, after, before, sa, sb = raw
        self.pose = np.array(pose, dtype=object)
        self.target = np.array(target, dtype=object)
        self.after = np.array(after, dtype=float)
        self.before = np.array(before, dtype=float)
        keys = ["count", "mean", "rms", "p95", "max"]
        self.after_stats: Dict[str, float] = dict(zip(keys, sa))
        self.before_stats: Optional[Dict[str, float]] = None if sb is None else dict(zip(keys, sb))
        self.after_stats["count"] = int(self.after_stats["count"])
        if self.before_stats is not None:
            self.before_stats["count"] = int(self.before_stats["count"])
        self._json_of: Optional[Callable[[int], Tuple[str, List[str]]]] = None

    def to_json(self, worst: int = 5) -> str:
        """The verification file ``axcal verify --out`` writes, byte for byte (``worst``: how
        many of the largest errors it lists, ``--worst``)."""
        if self._json_of is None:
            raise OptionsError("this Verification was not made by Calibration.verify")
        text, _ = self._json_of(int(worst))
        return str(text)

    def __repr__(self) -> str:
        b = "" if self.before_stats is None else f", before rms {self.before_stats['rms']:.4g}"
        return f"Verification({self.after_stats['count']} points, after rms {self.after_stats['rms']:.4g}{b})"


class Calibration:
    """An identified model: the result file's content as numpy arrays.

    Every value is the one ``axcal identify`` writes to its result file (docs/formats.md), in
    the robot's units: ``axes_point``/``axes_direction`` (n, 3) at the reference configuration,
    tracker frame; ``axes_point_std``/``axes_direction_std_urad`` (n,) 1-sigma (NaN where not
    defined); ``targets`` (m, 3) with ``target_names`` and ``target_std``; ``joint_values``
    (P, n) per pose (``pose_ids``), θ relative to ``reference_q`` (degrees for R);
    ``residuals`` (K, 3) prediction − measurement per point with ``residual_pose``,
    ``residual_target``, ``residual_outlier``; ``dh``/``mdh`` as structured arrays; ``result``
    the whole document as a dict.

    ``covariance`` (p, p): the covariance of the fitted coordinates, in the order and with the
    names of ``parameter_names`` (= the result's ``identifiability.parameter_names``: per
    axis ``"axis J direction (tilt 1|2)"`` in rad and ``"axis J position (across 1|2)"`` in the
    length unit, tangent coordinates across the axis; ``"target T x|y|z"`` in the length unit;
    per joint-angle term coefficient its name, in rad (or mm) per unit of φ), so that
    ``sqrt(diag)`` is ``identifiability["parameter_std"]``; None where identify gives none
    (closed form, a truth). Full precision after :func:`identify`; from a result file it is
    formed from the file's correlations, which carry 6 decimals.

    ``terms``: the result's joint-angle terms section (docs/formats.md) as a dict, or None:
    ``model``, ``source``, ``coefficients`` (joint, term, name, value, std, unit), ``curves``
    (per joint ``q``, ``correction``, ``std`` over the calibrated range) and, for
    ``terms="auto"``, ``selection``. ``term_curves`` maps each joint to those curves as
    (K, 3) arrays of q, correction, 1σ.
    """

    _robot: Robot

    def __init__(self, native: Any) -> None:
        self._native = native
        self._json: str = native.to_json()
        self.result: Dict[str, Any] = _json.loads(self._json)
        d = self.result
        axes = d["axes"]
        self.method: str = d.get("method", "")
        self.length_unit: str = d.get("length_unit", "mm")
        self.joint_kinds: List[str] = [a["kind"] for a in axes]
        self.axes_point = np.array([a["point"] for a in axes], dtype=float).reshape(-1, 3)
        self.axes_direction = np.array([a["direction"] for a in axes], dtype=float).reshape(-1, 3)
        self.axes_point_std = np.array([_nan(a.get("point_std")) for a in axes], dtype=float)
        self.axes_direction_std_urad = np.array([_nan(a.get("direction_std_urad")) for a in axes], dtype=float)
        self.reference_q = np.array(d.get("reference_q", []), dtype=float)
        self.target_names: List[str] = list(d.get("targets", {}).keys())
        self.targets = np.array(list(d.get("targets", {}).values()), dtype=float).reshape(-1, 3)
        tstd = d.get("target_std", {})
        self.target_std = np.array([_nan(tstd.get(t)) for t in self.target_names], dtype=float)
        self.pose_ids: List[str] = list(d.get("joint_values", {}).keys())
        self.joint_values = np.array(list(d.get("joint_values", {}).values()), dtype=float).reshape(len(self.pose_ids), -1)
        res = d.get("residuals", {})
        pts = res.get("points", [])
        self.residuals = np.array([p["r"] for p in pts], dtype=float).reshape(-1, 3)
        self.residual_pose = np.array([p["pose"] for p in pts], dtype=object)
        self.residual_target = np.array([p["target"] for p in pts], dtype=object)
        self.residual_outlier = np.array([bool(p.get("outlier", False)) for p in pts], dtype=bool)
        self.rms: float = float(res.get("rms", float("nan")))
        self.max: float = float(res.get("max", float("nan")))
        self.outlier_points: List[Tuple[str, str]] = [(o["pose"], o["target"]) for o in res.get("outlier_points", [])]
        self.dh = _dh_table(d.get("dh", []))
        self.mdh = _dh_table(d.get("mdh", []))
        self.identifiability: Optional[Dict[str, Any]] = d.get("identifiability")
        self.sigma_hat: Optional[float] = d.get("sigma_hat")
        self.warnings: List[str] = list(d.get("warnings", []))
        cov = native.covariance()
        self.parameter_names: List[str] = [] if cov is None else list(cov[0])
        self.covariance: Optional[np.ndarray] = None if cov is None else np.array(cov[1], dtype=float).reshape(len(cov[0]), len(cov[0]))
        self.terms: Optional[Dict[str, Any]] = d.get("terms")
        self.term_curves: Dict[int, np.ndarray] = {
            int(c["joint"]): np.column_stack([c["q"], c["correction"], c["std"]]).astype(float) for c in (self.terms or {}).get("curves", [])
        }

    @classmethod
    def from_json_file(cls, path: PathLike, robot: Robot) -> "Calibration":
        """Reads a result file (as ``axcal verify``/``compensate`` do)."""
        return _bind(cls(_axcal.Calibration.from_json_file(_os.fspath(path), robot._native)), robot)

    def to_json(self) -> str:
        """The result file, byte for byte as ``axcal identify --out`` writes it."""
        return self._json

    def verify(self, data: Dataset) -> Verification:
        """Errors on held-out poses with readings (as ``axcal verify``, the result's joint-angle
        terms included). ``Verification.to_json()`` is the file ``axcal verify --out`` writes."""
        native = data._for(self._robot)
        v = Verification(self._native.verify(native))
        v._json_of = lambda worst: _axcal.calibration_verify_json(self._native, native, worst)
        return v

    def predict(
        self,
        q: ArrayLike,
        target: Union[None, str, Sequence[str]] = None,
        dirs: Optional[ArrayLike] = None,
        commanded: Optional[ArrayLike] = None,
        times: Optional[ArrayLike] = None,
    ) -> np.ndarray:
        """Where the targets are at joint values ``q`` under the calibrated model, its
        joint-angle terms, curve tables and drift included (the prediction ``axcal verify``
        scores), tracker frame, length unit.

        ``q``: (K, n) or (n,) physical joint values (degrees / length unit, as in the files).
        ``target``: one name for every row -> (K, 3); one name per row -> (K, 3); None -> every
        target of the result, (K, m, 3) in ``target_names`` order. ``dirs``: (K, n) approach
        sign per row and joint (-1, 0, +1) for ``direction`` terms; None = before any motion.
        ``commanded``: (K, n) commanded joint values for ``commanded`` terms (the blend of
        reading and command); None = not applied, as verify without c1..cN columns.
        ``times``: (K,) each row's time on the calibration run's clock (the ``time``/``order``
        column) for a drift model; None (or NaN) = the run's end, as verify without a time
        column. A reading outside a curve table's calibrated range raises OptionsError naming
        the joint and the range (the tables are never extrapolated)."""
        qa = _floats(q, "q")
        single = qa.ndim == 1
        if single:
            qa = qa.reshape(1, -1)
        n = len(self.joint_kinds)
        if qa.ndim != 2 or qa.shape[1] != n:
            raise OptionsError(f"q: expected a (K, {n}) array (one value per joint), got shape {_floats(q, 'q').shape}")
        k = qa.shape[0]
        d = None
        if dirs is not None:
            da = _floats(dirs, "dirs").reshape(-1, n) if single else _floats(dirs, "dirs")
            if da.shape != (k, n):
                raise OptionsError(f"dirs: expected a ({k}, {n}) array of -1, 0, +1, got shape {da.shape}")
            d = da.tolist()
        c = None
        if commanded is not None:
            ca = _floats(commanded, "commanded").reshape(-1, n) if single else _floats(commanded, "commanded")
            if ca.shape != (k, n):
                raise OptionsError(f"commanded: expected a ({k}, {n}) array like q, got shape {ca.shape}")
            c = ca.tolist()
        tt = None
        if times is not None:
            ta = _floats(times, "times").reshape(-1)
            if ta.shape != (k,):
                raise OptionsError(f"times: expected {k} values (one per row of q), got shape {np.shape(times)}")
            tt = ta.tolist()
        if target is None:
            names = self.target_names
            rows = [r for r in qa.tolist() for _ in names]
            dd = None if d is None else [r for r in d for _ in names]
            cc = None if c is None else [r for r in c for _ in names]
            tn = None if tt is None else [t for t in tt for _ in names]
            p = _axcal.calibration_predict_at(self._native, rows, [t for _ in range(k) for t in names], dd, cc, tn)
            out = np.array(p, dtype=float).reshape(k, len(names), 3)
        else:
            ts = [target] * k if isinstance(target, str) else [str(t) for t in target]
            if len(ts) != k:
                raise OptionsError(f"target: expected one name or {k} names (one per row of q), got {len(ts)}")
            out = np.array(_axcal.calibration_predict_at(self._native, qa.tolist(), ts, d, c, tt), dtype=float).reshape(k, 3)
        return out[0] if single else out

    @property
    def joint_tables(self) -> Dict[int, Dict[str, Any]]:
        """Each curved joint's table (``identify --terms J:curve...``) at its knots, the numbers
        ``axcal convert --to joint-table`` writes: joint (1-based) -> ``unit`` ("deg", or the
        length unit for a prismatic joint), ``range`` (lo, hi) calibrated (never
        extrapolated), ``periodic``, and arrays ``q``, ``correction`` (what the model adds to
        the joint value there), ``shape`` (the correction without the part the geometry
        carries) and ``std`` (1σ of the shape; NaN without covariance). Empty without tables."""
        out: Dict[int, Dict[str, Any]] = {}
        for j, unit, rng, periodic, q, corr, shape, std in _axcal.calibration_joint_tables(self._native):
            out[int(j)] = {
                "unit": unit,
                "range": (float(rng[0]), float(rng[1])),
                "periodic": bool(periodic),
                "q": np.array(q, dtype=float),
                "correction": np.array(corr, dtype=float),
                "shape": np.array(shape, dtype=float),
                "std": np.array(std, dtype=float),
            }
        return out

    def joint_correction(self, joint: int, q: ArrayLike) -> np.ndarray:
        """Joint ``joint``'s (1-based) table at readings ``q`` (degrees / length unit): the
        correction the model adds there, NaN outside the calibrated range."""
        n = len(self.joint_kinds)
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 1 <= joint <= n:
            big = isinstance(joint, (int, np.integer)) and not isinstance(joint, bool) and abs(int(joint)) >= 10**20
            shown = f"{float(joint):.3g}" if big else (repr(joint) if len(repr(joint)) <= 40 else repr(joint)[:39] + "…")
            raise OptionsError(f"joint={shown}: give a joint number 1..{n}")
        qa = _floats(q, "q")
        return np.array(_axcal.calibration_joint_correction(self._native, int(joint), qa.reshape(-1).tolist()), dtype=float).reshape(qa.shape)

    def drift_at(self, times: Optional[ArrayLike] = None) -> Optional[np.ndarray]:
        """The tracker's drift (``identify --drift``) at ``times`` on the run's clock (clamped
        to the run; None = the run's end): (K, 4, 4) homogeneous transforms of the tracker
        frame (translation in the length unit), a chain point y seen at ``T @ [y, 1]``; (4, 4)
        for a single time or None. None when the result models no drift."""
        ta = None if times is None else _floats(times, "times")
        single = ta is None or ta.ndim == 0
        tt = None if ta is None else ta.reshape(-1).tolist()
        d = _axcal.calibration_drift(self._native, tt)
        if d is None:
            return None
        m = np.array(d[2], dtype=float).reshape(-1, 4, 4)
        return m[0] if single else m

    @property
    def variance_components(self) -> Optional[Dict[str, Any]]:
        """The noise estimated from the data (``identify(..., variance_components=...)``):
        None without; else ``components``, name ("range", "angle", "isotropic",
        "repeatability") -> ``sigma``, ``std`` (its 1σ; None when ``at_boundary``: held, the data cannot tell it from zero), ``unit`` (the length unit; "urad" for
        the angle), ``redundancy`` and ``rows``; ``correlation`` (K, K) of the estimates in the
        components' order; ``iterations``; ``converged``."""
        v = _axcal.calibration_variance_components(self._native)
        if v is None:
            return None
        comps, corr, iterations, converged = v
        return {
            "components": {
                name: {"sigma": float(s), "std": None if sd is None else float(sd), "at_boundary": sd is None, "unit": unit, "redundancy": float(red), "rows": float(rows)}
                for name, s, sd, unit, red, rows in comps
            },
            "correlation": np.array(corr, dtype=float).reshape(len(comps), len(comps)),
            "iterations": int(iterations),
            "converged": bool(converged),
        }

    @property
    def drift_span(self) -> Optional[Tuple[Tuple[float, float], List[float]]]:
        """The drift's run (first time, last time) and its breaks (the segments' starts after
        the first); None without a drift."""
        d = _axcal.calibration_drift(self._native, None)
        return None if d is None else ((float(d[0][0]), float(d[0][1])), [float(b) for b in d[1]])

    def _export(self, to: str, **kw: Any) -> str:
        text, warning = _axcal.calibration_export(self._native, to, **kw)
        if warning is not None:
            _warnings.warn(warning, stacklevel=3)
        return str(text)

    def to_dh(
        self,
        frame: str = "tracker",
        modified: bool = False,
        format: str = "md",
        compare_nominal: bool = False,
        parallel_deg: Optional[float] = None,
    ) -> str:
        """The DH (or, ``modified=True``, MDH) table ``axcal convert --to dh|mdh`` writes, byte
        for byte: ``frame`` "tracker" or "base" (the robot's nominal base as registered on the
        calibration data), ``format`` "md" or "csv", ``compare_nominal`` nominal / calibrated /
        difference / 1-sigma per parameter (base frame). A result with joint-angle terms warns
        (``warnings.warn``) as the CLI does: a DH table carries the geometry only."""
        if format not in ("md", "csv"):
            raise OptionsError(f"format: '{format}' is not one of md, csv")
        if modified and compare_nominal:
            raise OptionsError("compare_nominal: the comparison is of the standard DH table (modified=False)")
        return self._export("mdh" if modified else "dh", csv=format == "csv", frame=frame, compare_nominal=compare_nominal, parallel_deg=parallel_deg)

    def to_dh_deltas(self) -> str:
        """``axcal convert --to dh-deltas``: deltas to the nominal DH in Universal Robots'
        calibration.conf layout (base frame; needs the robot's nominal model)."""
        return self._export("dh-deltas")

    def to_urdf(self, frame: str = "tracker", update: Optional[PathLike] = None, tip: Optional[str] = None) -> str:
        """The URDF ``axcal convert --to urdf`` writes, byte for byte: ``frame`` "tracker" or
        "base"; ``update``: a nominal URDF whose movable joints' origins are replaced by the
        calibrated kinematics (its links, visuals and inertias kept; base frame), ``tip`` the
        link its chain ends at."""
        return self._export("urdf", frame=frame, update=None if update is None else _os.fspath(update), tip=tip)

    def report(
        self,
        out_dir: PathLike,
        verify: Union[None, "Dataset", "Verification", PathLike] = None,
        robot: Optional[PathLike] = None,
        tolerance: Optional[float] = None,
        **options: Any,
    ) -> str:
        """The HTML report ``axcal report`` writes (report.html, its SVG plots and CSV tables)
        into ``out_dir``, which also receives what it is made from: ``result.json`` (this
        calibration, as ``to_json()``), ``verify.json`` when ``verify`` is a Dataset of
        held-out poses or a Verification, and ``robot.toml`` (the robot's file text) unless
        ``robot`` names the robot file to use. ``tolerance`` in mm as ``--tolerance``; further
        ``axcal report`` options by keyword (``iso="iso.json"``, ``iso_rp=0.05``; True for a
        flag). Runs the CLI's own code in this process; errors raise as the CLI's. Returns the
        path of report.html."""
        out = _os.fspath(out_dir)
        _os.makedirs(out, exist_ok=True)

        def put(name: str, text: str) -> str:
            path = _os.path.join(out, name)
            tmp = f"{path}.tmp{_os.getpid()}"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
            _os.replace(tmp, path)
            return path

        argv = ["report", "--result", put("result.json", self._json), "--out", out]
        if verify is not None:
            if isinstance(verify, Dataset):
                verify = self.verify(verify)
            argv += ["--verify", put("verify.json", verify.to_json()) if isinstance(verify, Verification) else _os.fspath(verify)]
        argv += ["--robot", _os.fspath(robot) if robot is not None else put("robot.toml", self._robot.to_toml())]
        if tolerance is not None:
            argv.append(f"--tolerance={float(tolerance)!r}")  # `=`: a negative value is not a flag
        for key, value in options.items():
            flag = "--" + key.replace("_", "-")
            if value is True:
                argv.append(flag)
            elif value is not None and value is not False:
                argv.append(f"{flag}={_os.fspath(value) if isinstance(value, _os.PathLike) else value}")
        _axcal.run_command(argv)
        return _os.path.join(out, "report.html")

    def compensate(
        self,
        targets: Sequence[str],
        points: ArrayLike,
        seeds: Optional[ArrayLike] = None,
        tol_um: float = 1.0,
        singular: float = 10.0,
    ) -> Dict[str, np.ndarray]:
        """Joint values reaching desired positions of the named targets (robot base frame,
        length unit) under the calibrated model, as ``axcal compensate`` (its options
        ``--tol-um``, ``--singular``). Returns a dict of arrays, one entry per row: ``q`` (K, n)
        physical joint values (degrees / length unit; NaN where unreachable), ``filtered``
        (K, 3) Cartesian targets for a nominal-model controller, ``residual_um``,
        ``sigma_min`` (length unit per rad) and ``status`` (ok, unreachable,
        near-singularity, outside-limits). ``seeds``: (K, n) readings to start from, else the
        nominal inverse kinematics from home."""
        pts = _floats(points, "points")
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise OptionsError(f"points: expected a (K, 3) array, got shape {pts.shape}")
        n = len(self.joint_kinds)
        sd = None
        if seeds is not None:
            s = _floats(seeds, "seeds")
            if s.shape != (len(pts), n):
                raise OptionsError(f"seeds: expected a ({len(pts)}, {n}) array (one reading per row and joint), got shape {s.shape}")
            sd = s.tolist()
        q, f, r, smin, st = self._native.compensate([str(t) for t in targets], pts.tolist(), sd, float(tol_um), float(singular))
        return {
            "q": np.array(q, dtype=float).reshape(len(pts), -1),
            "filtered": np.array(f, dtype=float).reshape(-1, 3),
            "residual_um": np.array(r, dtype=float),
            "sigma_min": np.array(smin, dtype=float),
            "status": np.array(st, dtype=object),
        }

    def __reduce__(self) -> Any:
        # the result file's text, the covariance at full precision, the robot
        return (_distributed.restore_calibration, _distributed.calibration_state(self))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Calibration) and _distributed.calibration_eq(self, other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Calibration(method={self.method!r}, {len(self.joint_kinds)} axes, rms {self.rms:.4g} {self.length_unit}, {len(self.outlier_points)} outliers)"


def _bind(cal: Calibration, robot: Robot) -> Calibration:
    cal._robot = robot
    return cal


def identify(
    robot: Union[Robot, PathLike],
    data: Union[Dataset, PathLike],
    method: str = "chain",
    terms: Union[None, str, Sequence[str]] = None,
    *,
    parallel_deg: Optional[float] = None,
    refuse_moved_home: bool = False,
    cv_folds: int = 5,
    cv_seed: int = 1,
    variance_components: Optional[str] = None,
    drift: Union[None, str, int] = None,
    drift_breaks: Union[None, str, Sequence[Union[str, float]]] = None,
    drift_stiffness: Optional[float] = None,
) -> Calibration:
    """Identifies the robot's axes and targets (as ``axcal identify``).

    ``method``: ``"closed-form"`` (the seed paper's two poses per sweep), ``"circle"`` or
    ``"chain"`` (the whole-chain robust least squares). ``terms``: joint-angle error terms
    fitted with the chain (data with readings), as ``--terms``: None (the robot file's
    ``[[terms]]``, else none), ``"none"``, ``"auto"`` (chosen per joint by ``cv_folds``-fold
    cross-validation by pose, folds seeded by ``cv_seed``), or a list such as
    ``"2:scale+harmonic1,3:gravity"`` or ``["2:scale+harmonic1", "3:gravity"]`` (items
    joined by commas). ``parallel_deg``: consecutive axes within this angle (degrees) of
    parallel get Hayati's β (default: the CLI's, ``axcal::tol::PARALLEL_AXES_DEG``).
    ``variance_components``: as ``--variance-components``: ``"auto"`` or a list of
    ``range``, ``angle``, ``isotropic``, ``repeatability`` (the noise estimated from the data,
    LS-VCE/REML; :attr:`Calibration.variance_components`); None: off. ``drift``: the tracker's
    drift over the run (data with a ``time`` or ``order`` column), as ``--drift``: ``"auto"``,
    a number of knot intervals, or ``"none"``; None: none, except that ``terms="auto"`` weighs
    one where the data have a time or order column (``"none"`` leaves it out).
    ``drift_breaks`` (times, or ``"auto"`` among them) and ``drift_stiffness`` (length unit) as
    ``--drift-breaks`` and ``--drift-stiffness``. The result equals the CLI's result file.
    """
    r = _robot(robot)
    d = data if isinstance(data, Dataset) else Dataset.from_csv(data, r)
    if terms is not None and not isinstance(terms, str):
        terms = ",".join(str(t) for t in terms)
    if drift_breaks is not None and not isinstance(drift_breaks, str):
        drift_breaks = ",".join(repr(float(t)) if not isinstance(t, str) else t for t in drift_breaks)
    native = _axcal.identify(
        r._native,
        d._for(r),
        method,
        terms,
        parallel_deg,
        refuse_moved_home,
        int(cv_folds),
        int(cv_seed),
        variance_components,
        None if drift is None else str(drift),
        drift_breaks,
        None if drift_stiffness is None else repr(float(drift_stiffness)),
    )
    return _bind(Calibration(native), r)


# --------------------------------------------------------------------------- simulate


class Simulation:
    """A simulated calibration: ``robot`` (nominal model, as the robot file ``axcal simulate``
    writes), ``data`` (the sweeps), ``validation`` (random poses with readings) and ``truth``
    (the true model as a :class:`Calibration`, method ``"truth"``: ``truth.json``)."""

    def __init__(self, robot: Robot, data: Dataset, validation: Dataset, truth: Calibration) -> None:
        self.robot = robot
        self.data = data
        self.validation = validation
        self.truth = truth

    def __iter__(self) -> Any:
        return iter((self.robot, self.data, self.validation, self.truth))

    def __repr__(self) -> str:
        return f"Simulation({self.robot!r}, {len(self.data)} points, {len(self.validation)} validation points)"


def simulate(
    robot: Union[Robot, str, "_os.PathLike[str]"] = "industrial6",
    *,
    seed: int = 1,
    noise: float = 0.0,
    tracker: Optional[Tuple[float, float]] = None,
    outliers: float = 0.0,
    targets: int = 2,
    target_distance: float = 100.0,
    poses: int = 20,
    range_deg: float = 90.0,
    range_p: float = 100.0,
    readings: bool = False,
    validation: int = 20,
) -> Simulation:
    """A robot with known errors, its dataset, validation poses and truth, in memory
    (as ``axcal simulate``: the same seed gives the CLI's files' numbers — the data as the
    measurement file holds them, coordinates to 1e-9 of the length unit — so identify on them
    gives exactly what it gives on the CLI's files).

    ``robot``: a :class:`Robot` with a nominal model, a preset name (``industrial6``,
    ``ur-like``, ``scara``) or a robot-file path. ``noise``: isotropic 1-sigma per coordinate;
    ``tracker``: (σ along the beam, σ angle µrad) instead. Lengths in the robot's unit.
    """
    if isinstance(robot, Robot):
        r = robot
    elif isinstance(robot, str) and robot in _axcal.presets():
        r = Robot.preset(robot)
    else:
        r = Robot.from_toml(robot)
    rob, data, val, truth = _axcal.simulate(
        r._native, seed, noise, tracker, outliers, targets, target_distance, poses, range_deg, range_p, readings, validation
    )
    R = Robot._wrap(rob)
    return Simulation(R, Dataset._from_native(data, R), Dataset._from_native(val, R), _bind(Calibration(truth), R))


# --------------------------------------------------------------------------- plan


class Plan:
    """A measurement plan, as ``axcal plan`` writes it: ``csv`` is the plan file's text
    (the measurement file's layout, x/y/z predicted at the nominal model in the base frame,
    q the joint values to command), ``summary`` the ``.json`` beside it (as a dict; ``summary_json``
    its exact text), ``text`` the report the CLI prints. ``validation_rms``/``validation_p95``:
    the predicted position error over the validation region (length unit; NaN when the plan
    leaves a parameter unidentifiable), ``baseline_rms`` the evenly spaced sweeps' figure."""

    def __init__(self, csv_text: str, summary_json: str, text: str) -> None:
        self.csv = csv_text
        self.summary_json = summary_json
        self.summary: Dict[str, Any] = _json.loads(summary_json)
        self.text = text

    @property
    def validation_rms(self) -> float:
        return _nan(self.summary["predicted"]["validation_rms"])

    @property
    def validation_p95(self) -> float:
        return _nan(self.summary["predicted"]["validation_p95"])

    @property
    def baseline_rms(self) -> float:
        return _nan(self.summary["baseline"]["validation_rms"])

    @property
    def q(self) -> np.ndarray:
        """(poses, n) joint values to command (file units: degrees, length unit), one row a pose."""
        rows = [r for r in _csv.reader(l for l in self.csv.splitlines() if not l.startswith("#"))]
        head, body = rows[0], rows[1:]
        cols = [i for i, h in enumerate(head) if h.startswith("q")]
        pose_col = head.index("pose")
        seen: Dict[str, List[float]] = {}
        for r in body:
            seen.setdefault(r[pose_col], [float(r[i]) for i in cols])
        return np.array(list(seen.values()), dtype=float)

    def write(self, path: PathLike) -> None:
        """Writes the plan file and its summary beside it (``.json``), as the CLI does."""
        p = _Path(path)
        p.write_text(self.csv)
        p.with_suffix(".json").write_text(self.summary_json)

    def __repr__(self) -> str:
        return f"Plan(mode={self.summary['mode']!r}, budget={self.summary['budget']}, validation_rms={self.validation_rms:.4g})"


def plan(
    robot: Union[Robot, PathLike],
    *,
    mode: str = "sweeps",
    budget: Optional[int] = None,
    criterion: str = "i",
    seed: int = 1,
    validation_region: str = "limits",
    validation_poses: int = 200,
    iterations: int = 150,
    candidates: int = 32,
    plan_file: Optional[str] = None,
) -> Plan:
    """The poses to measure and the accuracy they will give, as ``axcal plan`` (same options,
    same bytes: ``plan_file`` is the name recorded in the summary, as the CLI records its
    ``--out``). The robot needs [[nominal]], [[limits]] and [tracker] with ``position_in_base``.
    The GIL is released while it searches."""
    r = _robot(robot)
    csv_text, summary, text = _axcal.plan(
        r._native, mode, budget, criterion, seed, validation_region, validation_poses, iterations, candidates, plan_file
    )
    return Plan(csv_text, summary, text)


def presets() -> List[str]:
    """Names of the built-in robots."""
    return list(_axcal.presets())


# --------------------------------------------------------------------------- study


StudyPart = _axcal.StudyPart
"""One shard's block partials; picklable (any executor can return it); ``.to_json()`` is the
``partials-I-of-N.json`` text ``axcal study --shard`` writes; ``StudyPart.from_json(text)``."""


class StudyResult:
    """A study's table (``study.csv``): ``.csv`` (the same bytes as the CLI's), ``.markdown``
    (``study.md``), ``.columns``, ``.to_numpy()`` (a structured array), ``.to_pandas()``."""

    _STR = {"noise", "outlier_mm", "estimator"}
    _INT = {"poses", "targets", "trials", "failures"}

    def __init__(self, csv_text: str, markdown: str) -> None:
        self.csv = csv_text
        self.markdown = markdown
        rows = list(_csv.reader(_io.StringIO(csv_text)))
        self.columns: List[str] = rows[0]
        self._rows = rows[1:]

    def to_numpy(self) -> np.ndarray:
        """The table as a numpy structured array, one record per grid point × estimator."""

        def kind(c: str) -> Any:
            if c in self._STR:
                return object
            if c in self._INT:
                return np.int64
            if c == "readings":
                return np.bool_
            return float

        dt = np.dtype([(c, kind(c)) for c in self.columns])
        out = np.zeros(len(self._rows), dtype=dt)
        for i, row in enumerate(self._rows):
            out[i] = tuple(
                v if kind(c) is object else (v == "true" if c == "readings" else (int(v) if kind(c) is np.int64 else (float(v) if v else float("nan"))))
                for c, v in zip(self.columns, row)
            )
        return out

    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""
        return _pandas().read_csv(_io.StringIO(self.csv))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, StudyResult) and self.csv == other.csv and self.markdown == other.markdown

    __hash__ = None  # type: ignore[assignment]

    def __len__(self) -> int:
        return len(self._rows)

    def __repr__(self) -> str:
        return f"StudyResult({len(self._rows)} rows × {len(self.columns)} columns)"


def _config_args(config: Union[Mapping[str, Any], PathLike]) -> Dict[str, Any]:
    if isinstance(config, Mapping):
        return {"json": _json.dumps(dict(config)), "base": _os.getcwd()}
    return {"path": _os.fspath(config)}


def _shard(shard: Union[None, str, Tuple[int, int]]) -> Tuple[int, int]:
    if shard is None:
        return (0, 1)
    if isinstance(shard, str):
        i, _, n = shard.partition("/")
        try:
            return (int(i), int(n))
        except ValueError:
            raise OptionsError(f"invalid option: --shard '{shard}': use I/N with 0 ≤ I < N") from None
    return (int(shard[0]), int(shard[1]))


StudySpec = _axcal.StudySpec
"""One shard of a study, self-contained and picklable: ``.to_json()`` is the
``shard-I-of-N.json`` text ``axcal study plan`` writes, ``StudySpec.from_json(text)``,
``.shard`` (I, N), ``.trials``."""


def study_plan(config: Union[Mapping[str, Any], PathLike], shards: int = 1) -> List["_axcal.StudySpec"]:
    """The ``shards`` shard specs of a study (as ``axcal study plan --shards N``): each is
    self-contained (the configuration, the robot file's text, the folder a plan is read
    from) and picklable; :func:`run_shard` runs one anywhere, :func:`study_merge` merges
    the parts to the bytes of one unsharded run, whatever their order."""
    return list(_axcal.study_plan(shards=int(shards), **_config_args(config)))


def study_round(spec: "_axcal.StudySpec", parts: Sequence["_axcal.StudyPart"], shards: int = 16) -> List["_axcal.StudySpec"]:
    """The next round of an adaptive study (``trials = "auto"``) as at most ``shards`` specs,
    given every part completed so far (any order): the blocks the single-process run would
    run next, decided from the completed blocks in block order; empty when every grid point
    has stopped. ``spec``: the study's one spec, ``study_plan(config, shards=1)[0]``. Run each
    spec with :func:`run_shard` anywhere, then plan the next round with all parts; when it is
    empty, :func:`study_merge` the parts (the single-process run's table, bit for bit)."""
    return list(_axcal.study_round(spec, list(parts), int(shards)))


def run_shard(spec: "_axcal.StudySpec", threads: Optional[int] = None) -> "_axcal.StudyPart":
    """Runs one shard spec: a pure function of the spec (each trial seeded from the study
    seed, its grid point and its index; blocks of trials aggregated in order), the GIL
    released. ``threads``: worker threads (default all cores; results do not depend on it)."""
    return _axcal.run_shard(spec, threads)


@overload
def study(
    config: Union[Mapping[str, Any], PathLike], shard: None = None, *, threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None, executor: Any = None, shards: Optional[int] = None,
    retries: int = 2, bar: Optional[bool] = None,
) -> StudyResult: ...  # fmt: skip
@overload
def study(
    config: Union[Mapping[str, Any], PathLike], shard: Union[str, Tuple[int, int]], *, threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> "_axcal.StudyPart": ...  # fmt: skip
def study(
    config: Union[Mapping[str, Any], PathLike],
    shard: Union[None, str, Tuple[int, int]] = None,
    *,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
    executor: Any = None,
    shards: Optional[int] = None,
    retries: int = 2,
    bar: Optional[bool] = None,
) -> Any:
    """Runs a Monte Carlo noise study (as ``axcal study``, docs/studies.md).

    ``config``: a study file path (TOML) or a dict of its fields (``{"seed": 7, "trials": 200,
    "grid": {"sigma": [0.02], "range_deg": [20, 90]}}``; ``robot_file`` relative to the
    working folder). Without ``shard``: the table (:class:`StudyResult`, the CLI's
    ``study.csv``). With ``shard=(i, n)`` or ``"i/n"``: that shard's :class:`StudyPart`, to be
    merged with :func:`study_merge` — shards run anywhere (``concurrent.futures``, Dask, Ray)
    and merge to the same bytes as one run. ``threads``: worker threads (default all cores;
    results do not depend on it). ``progress(done, total)``: called about once per percent.

    ``executor``: anything with the ``concurrent.futures.Executor`` interface (a Dask
    ``Client(...).get_executor()``, ``ProcessPoolExecutor``, a Ray adaptor): the study is cut
    into ``shards`` shard specs (default 16), each run there by :func:`run_shard` (with
    ``threads`` threads per shard), a shard that fails is submitted again up to ``retries``
    times (a retried shard gives the same bits), and the table is the bytes of the
    single-process run. ``progress(done_trials, total_trials)`` is then called once per
    completed shard; ``bar``: one progress line on stderr over completed shards (default: when
    stderr is a terminal and no ``progress`` is given). An adaptive study (``trials =
    "auto"``) runs over the executor in rounds: each round's blocks (as the single-process
    run would run them next, decided from the completed blocks in block order) are cut into
    at most ``shards`` specs (:func:`study_round`); ``progress`` and the bar then count the
    current round's shards and trials.
    """
    if executor is not None:
        if shard is not None:
            raise OptionsError("invalid option: study: give shard= or executor=, not both")
        n = 16 if shards is None else int(shards)
        (one,) = study_plan(config, shards=1)
        if one.adaptive:
            # trials = "auto": rounds, each planned from the parts completed before
            # (in block order, whatever order they arrived in), so the table is the
            # single-process run's whatever the executor, shard count or order
            parts: List[Any] = []
            while True:
                specs = _axcal.study_round(one, parts, n)
                if not specs:
                    break
                parts += _distributed.run_specs(specs, executor, retries=int(retries), threads=threads, progress=progress, bar=bar)
            return StudyResult(*_axcal.study_merge(parts))
        specs = study_plan(config, shards=n)
        parts = _distributed.run_specs(specs, executor, retries=int(retries), threads=threads, progress=progress, bar=bar)
        return StudyResult(*_axcal.study_merge(parts))
    if shards is not None:
        raise OptionsError("invalid option: study: shards= needs executor= (or use study_plan)")
    part = _axcal.study_run(shard=_shard(shard), threads=threads, progress=progress, **_config_args(config))
    if shard is None:
        return StudyResult(*_axcal.study_merge([part]))
    return part


def study_merge(parts: Iterable[Union["_axcal.StudyPart", str, "_os.PathLike[str]"]]) -> StudyResult:
    """Merges the shards of one study (:class:`StudyPart` objects, partials JSON text, or
    paths to ``partials*.json`` files or to folders holding them, as ``axcal study merge``)
    into its table: the same bytes as one unsharded run."""
    natives = []
    for p in parts:
        if isinstance(p, _axcal.StudyPart):
            natives.append(p)
        elif isinstance(p, str) and p.lstrip().startswith("{"):
            natives.append(_axcal.StudyPart.from_json(p))
        else:
            path = _Path(p)
            files = sorted(f for f in path.iterdir() if f.name.startswith("partials") and f.name.endswith(".json")) if path.is_dir() else [path]
            for f in files:
                try:
                    text = f.read_text(encoding="utf-8")
                except OSError as e:
                    raise FileError(f"{f}: {e.strerror}", str(f), None, str(e.strerror)) from None
                natives.append(_axcal.StudyPart.from_json(text, str(f)))
    if not natives:
        raise OptionsError("invalid option: no partials to merge")
    return StudyResult(*_axcal.study_merge(natives))
