"""ISO 9283 acceptance (docs/iso9283.md): :func:`iso9283_plan` and :func:`iso9283_evaluate`,
the library calls ``axcal iso9283 plan|evaluate`` makes, with numpy arrays of the figures."""

from __future__ import annotations

import json as _json
import os as _os
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _axcal
from ._errors import OptionsError

PathLike = Union[str, "_os.PathLike[str]"]

__all__ = ["IsoPlan", "IsoModel", "IsoEvaluation", "iso9283_plan", "iso9283_evaluate"]


def _robot(robot: Any) -> Any:
    from . import Robot

    if isinstance(robot, Robot):
        return robot
    if isinstance(robot, (str, _os.PathLike)):
        return Robot.from_toml(robot)
    raise OptionsError(f"invalid option: robot: give a Robot or a robot file path, not {type(robot).__name__}")


def _result(result: Any) -> Any:
    from . import Calibration

    if result is None:
        return None
    if isinstance(result, Calibration):
        return result._native
    if isinstance(result, (str, _os.PathLike)):
        return _os.fspath(result)
    raise OptionsError(f"invalid option: result: give a Calibration or a result file path, not {type(result).__name__}")


def _write(path: PathLike, text: str, inputs: Sequence[str]) -> None:
    """Atomically, as the CLI's ``--out``; an input file (``inputs``) is refused with :class:`OptionsError`."""
    _axcal.iso9283_write(_os.fspath(path), text, list(inputs))


class IsoPlan:
    """An ISO 9283 test plan, as ``axcal iso9283 plan`` writes it: ``csv`` is the test file's
    text (the bytes ``--out`` writes). Per pose P1..P5 (rows): ``positions`` (5, 3) the commanded
    TCP position (base frame, length unit), ``q`` (5, n) the joint values to command (the file's
    q columns at full precision: calibrated IK with a result, else nominal), ``q_nominal`` (5, n)
    the nominal IK's; with a result ``filtered`` (5, 3) the filtered target a nominal controller
    is sent and ``ik_residual`` (5,) the calibrated IK's residual (length unit), else None.
    ``edge``, ``centre`` (3,): the cube (base frame); ``checks``: what was checked, ``not_checked``:
    what was not and why; ``inputs``: the input files, which :meth:`write` refuses."""

    def __init__(self, d: Dict[str, Any]) -> None:
        self.csv: str = d["csv"]
        self.edge: float = d["edge"]
        self.centre = np.array(d["centre"], dtype=float)
        self.cycles: int = d["cycles"]
        self.tcp: str = d["tcp"]
        self.checks: List[str] = list(d["checks"])
        self.not_checked: List[str] = list(d["not_checked"])
        self.inputs: List[str] = list(d["inputs"])
        self.in_tracker_frame: bool = d["in_tracker_frame"]
        self.length_unit: str = d["length_unit"]
        self.positions = np.array(d["positions"], dtype=float).reshape(-1, 3)
        self.q = np.array(d["q"], dtype=float)
        self.q_nominal = np.array(d["q_nominal"], dtype=float)
        self.filtered = None if d["filtered"] is None else np.array(d["filtered"], dtype=float).reshape(-1, 3)
        self.ik_residual = None if d["ik_residual"] is None else np.array(d["ik_residual"], dtype=float)

    def write(self, path: PathLike) -> None:
        """Writes the test file (atomically), as ``--out``; refuses an input file."""
        _write(path, self.csv, self.inputs)

    def __repr__(self) -> str:
        c = ", ".join(f"{v:.3f}" for v in self.centre)
        return f"IsoPlan(edge={self.edge:.3f} {self.length_unit}, centre=({c}), cycles={self.cycles}, tcp={self.tcp!r})"


def _q(v: Any) -> List[float]:
    return [v["value"], v["u"], v["U"]]


class IsoModel:
    """The figures under one model (``models[i]`` of the document) as arrays, read from the
    document itself. Per pose and target (k rows): ``pose``, ``target``, ``cycles``;
    ``commanded``, ``barycentre`` (k, 3); ``ap``, ``ap_u``, ``ap_U`` (k,) AP with its standard
    and expanded (k = 2) uncertainty; ``ap_xyz``, ``ap_xyz_u``, ``ap_xyz_U`` (k, 3);
    ``rp``, ``rp_u``, ``rp_U`` (k,). Orientation per pose (m rows): ``orientation_pose``,
    ``ap_abc_deg``, ``ap_abc_deg_u`` (m, 3), ``rp_abc_deg`` (m, 3). Distances (the standard's
    P2 -> P4, per target): ``distance_from``, ``distance_to``, ``distance_target``,
    ``distance_commanded``, ``ad``, ``ad_u``, ``ad_U``, ``rd`` (d,), ``ad_xyz`` (d, 3). Drift at
    P1 per target: ``drift_target``, ``dap``, ``drp`` (r,) and ``drift_groups`` (a list of
    (g, 2) arrays: each group's AP and RP)."""

    def __init__(self, m: Dict[str, Any]) -> None:
        self.model: str = m["model"]
        ps = m["poses"]
        self.pose: List[str] = [p["pose"] for p in ps]
        self.target: List[str] = [p["target"] for p in ps]
        self.cycles = np.array([p["cycles"] for p in ps], dtype=np.int64)
        self.commanded = np.array([p["commanded"] for p in ps], dtype=float).reshape(-1, 3)
        self.barycentre = np.array([p["barycentre"] for p in ps], dtype=float).reshape(-1, 3)
        a = np.array([_q(p["ap"]) for p in ps], dtype=float).reshape(-1, 3)
        self.ap, self.ap_u, self.ap_U = a[:, 0], a[:, 1], a[:, 2]
        x = np.array([[_q(c) for c in p["ap_xyz"]] for p in ps], dtype=float).reshape(-1, 3, 3)
        self.ap_xyz, self.ap_xyz_u, self.ap_xyz_U = x[:, :, 0], x[:, :, 1], x[:, :, 2]
        r = np.array([[p["rp"]["value"], p["rp"]["u"], p["rp"]["U"]] for p in ps], dtype=float).reshape(-1, 3)
        self.rp, self.rp_u, self.rp_U = r[:, 0], r[:, 1], r[:, 2]
        o = m["orientation"]
        self.orientation_pose: List[str] = [e["pose"] for e in o]
        ab = np.array([[_q(c) for c in e["ap_abc_deg"]] for e in o], dtype=float).reshape(-1, 3, 3)
        self.ap_abc_deg, self.ap_abc_deg_u = ab[:, :, 0], ab[:, :, 1]
        self.rp_abc_deg = np.array([e["rp_abc_deg"] for e in o], dtype=float).reshape(-1, 3)
        d = m["distances"]
        self.distance_from: List[str] = [e["from"] for e in d]
        self.distance_to: List[str] = [e["to"] for e in d]
        self.distance_target: List[str] = [e["target"] for e in d]
        self.distance_commanded = np.array([e["commanded"] for e in d], dtype=float)
        ad = np.array([_q(e["ad"]) for e in d], dtype=float).reshape(-1, 3)
        self.ad, self.ad_u, self.ad_U = ad[:, 0], ad[:, 1], ad[:, 2]
        self.ad_xyz = np.array([e["ad_xyz"] for e in d], dtype=float).reshape(-1, 3)
        self.rd = np.array([e["rd"] for e in d], dtype=float)
        dr = m["drift"]
        self.drift_target: List[str] = [e["target"] for e in dr]
        self.dap = np.array([e["dap"] for e in dr], dtype=float)
        self.drp = np.array([e["drp"] for e in dr], dtype=float)
        self.drift_groups = [np.array([[g["ap"], g["rp"]] for g in e["groups"]], dtype=float).reshape(-1, 2) for e in dr]

    def __repr__(self) -> str:
        return f"IsoModel({self.model!r}, {len(self.pose)} pose/target rows)"


class IsoEvaluation:
    """An ISO 9283 evaluation: ``json`` the document ``axcal iso9283 evaluate --out`` writes
    (the same bytes for the same inputs; ``doc`` parsed), ``models`` the per-pose figures by
    model name (``"nominal"``, ``"calibrated"``) as :class:`IsoModel` arrays."""

    def __init__(self, text: str, inputs: Sequence[str]) -> None:
        self.json = text
        self.inputs: List[str] = list(inputs)
        self.doc: Dict[str, Any] = _json.loads(text)
        self.models: Dict[str, IsoModel] = {m["model"]: IsoModel(m) for m in self.doc["models"]}

    @property
    def nominal(self) -> Optional[IsoModel]:
        return self.models.get("nominal")

    @property
    def calibrated(self) -> Optional[IsoModel]:
        return self.models.get("calibrated")

    def write(self, path: PathLike) -> None:
        """Writes the document (atomically), as ``--out``; refuses an input file."""
        _write(path, self.json, self.inputs)

    def __repr__(self) -> str:
        return f"IsoEvaluation({self.doc['poses']} poses x {self.doc['cycles']} cycles, models {list(self.models)})"


def _short(v: Any) -> str:
    """A value as an option message shows it: numbers of more than 20 digits in short form."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool) and abs(int(v)) >= 10**20:
        return f"{float(v):.3g}"
    r = " ".join(repr(v).split())  # one line (an array's repr spans several)
    return r if len(r) <= 40 else r[:39] + "…"


def iso9283_plan(
    robot: Any,
    *,
    result: Any = None,
    cube: Union[None, str, float] = "auto",
    centre: Optional[Sequence[float]] = None,
    cycles: int = 30,
    tcp: Optional[str] = None,
    orientation: Union[None, str, Sequence[float]] = None,
    tool: Optional[str] = None,
) -> IsoPlan:
    """The ISO 9283 test (``axcal iso9283 plan``, same options): ``robot`` a :class:`Robot` or
    robot-file path, ``result`` a :class:`Calibration` or result-file path (plan with the
    calibrated model), ``cube`` the edge (length unit) or ``"auto"``, ``centre`` x, y, z (base
    frame), ``cycles``, ``tcp`` the target that is the TCP, ``orientation`` the commanded
    orientation rx, ry, rz in degrees (``--orientation``; a string or three numbers) of ``tool``
    (a ``[[tool]]`` name; default the TCP target with the flange's axes). Bad values raise
    :class:`OptionsError` (a ValueError) naming the argument."""
    r = _robot(robot)
    if cube is not None and not isinstance(cube, (str, int, float, np.integer, np.floating)) or isinstance(cube, bool):
        raise OptionsError(f"invalid option: cube={_short(cube)}: give an edge length or 'auto'")
    c: Any = centre
    if centre is not None and not isinstance(centre, str):
        try:
            vals = list(centre)
            if any(isinstance(v, (complex, np.complexfloating)) for v in vals):
                raise TypeError("complex")
            c = [float(v) for v in vals]
        except (TypeError, ValueError):
            raise OptionsError(f"invalid option: centre={_short(centre)}: give x, y, z (three finite numbers)") from None
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)):
        raise OptionsError(f"invalid option: cycles={cycles!r}: give an integer (the standard's 30)")
    if not -(2**63) <= int(cycles) < 2**63:
        raise OptionsError(f"invalid option: cycles={_short(cycles)}: give at least 2 (the standard's 30)")
    edge: Any = None if cube is None else (cube if isinstance(cube, str) else float(cube))
    o: Optional[str] = None
    if orientation is not None:
        if isinstance(orientation, str):
            o = orientation
        else:
            try:
                o = ",".join(repr(float(v)) for v in orientation)
            except (TypeError, ValueError):
                raise OptionsError(f"invalid option: orientation={_short(orientation)}: give rx, ry, rz in degrees") from None
    return IsoPlan(_axcal.iso9283_plan(r._native, _result(result), edge, c, int(cycles), tcp, o, tool))


def iso9283_evaluate(
    robot: Any,
    measurements: Any,
    *,
    result: Any = None,
    commanded: Optional[PathLike] = None,
    seed: int = 9283,
    drift_cycles: int = 10,
) -> IsoEvaluation:
    """AP, RP, AD, RD and drift per pose with uncertainties (``axcal iso9283 evaluate``, same
    options): ``robot`` a :class:`Robot` or robot-file path, ``measurements`` a :class:`Dataset`
    or points-file path (read as the CLI reads it without import options), ``result`` a
    :class:`Calibration` or result-file path (adds the calibrated figures), ``commanded`` the
    planned test file, ``seed`` the Monte Carlo's. The document's ``measurements`` field is the
    dataset's source (the path as given)."""
    from . import Dataset

    r = _robot(robot)
    if isinstance(measurements, Dataset):
        m: Any = measurements._for(r)
    elif isinstance(measurements, (str, _os.PathLike)):
        m = _os.fspath(measurements)
    else:
        raise OptionsError(f"invalid option: measurements: give a Dataset or a points file path, not {type(measurements).__name__}")
    cmd = None if commanded is None else _os.fspath(commanded)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise OptionsError(f"invalid option: seed={_short(seed)}: give an integer in [0, 2^64)")
    if isinstance(drift_cycles, bool) or not isinstance(drift_cycles, (int, np.integer)) or not 0 <= drift_cycles < 2**63:
        raise OptionsError(f"invalid option: drift_cycles={_short(drift_cycles)}: give a non-negative integer (cycles per drift group)")
    text, inputs = _axcal.iso9283_evaluate(r._native, m, _result(result), cmd, int(seed), int(drift_cycles))
    return IsoEvaluation(text, inputs)
