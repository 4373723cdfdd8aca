"""Type stubs of the native half (axcal._axcal). Use the `axcal` package's classes."""

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

__version__: str

class Robot:
    @staticmethod
    def from_toml(path: str) -> Robot: ...
    @staticmethod
    def from_toml_str(text: str, source: str) -> Robot: ...
    @staticmethod
    def preset(name: str) -> Robot: ...
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def length_unit(self) -> str: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def home_q(self) -> List[float]: ...
    @property
    def nominal(self) -> Optional[List[Tuple[float, float, float, float, float]]]: ...

class Dataset:
    @staticmethod
    def from_file(
        path: str,
        robot: Robot,
        format: Optional[str] = None,
        columns: Optional[str] = None,
        delimiter: Optional[str] = None,
        decimal_comma: bool = False,
        length_unit: Optional[str] = None,
        angle_unit: str = "deg",
        poses: Optional[str] = None,
        sa_pose: str = "group",
        sa_target: Optional[str] = None,
        sa_split: Optional[str] = None,
    ) -> Dataset: ...
    @staticmethod
    def from_csv(path: str, robot: Robot) -> Dataset: ...
    @staticmethod
    def from_csv_str(text: str, source: str, robot: Robot) -> Dataset: ...
    @staticmethod
    def from_columns(
        robot: Robot,
        pose: Sequence[str],
        joint: Sequence[int],
        target: Sequence[str],
        points: Sequence[Sequence[float]],
        readings: Optional[Sequence[Sequence[float]]] = None,
        sigma: Optional[Sequence[float]] = None,
        sweep: Optional[Sequence[str]] = None,
        source: str = "<arrays>",
    ) -> Dataset: ...
    def to_csv(self) -> str: ...
    def rows(
        self,
    ) -> Tuple[List[str], List[int], List[str], List[str], List[float], Optional[List[float]], List[float], List[int]]: ...
    @property
    def targets(self) -> List[str]: ...
    @property
    def has_readings(self) -> bool: ...
    @property
    def source(self) -> str: ...
    @property
    def pose_count(self) -> int: ...
    def __len__(self) -> int: ...

class Calibration:
    def to_json(self) -> str: ...
    @staticmethod
    def from_json_file(path: str, robot: Robot) -> Calibration: ...
    def verify(
        self, data: Dataset
    ) -> Tuple[List[str], List[str], List[float], List[float], Tuple[float, float, float, float, float], Optional[Tuple[float, float, float, float, float]]]: ...
    def compensate(
        self,
        target: Sequence[str],
        points: Sequence[Sequence[float]],
        seeds: Optional[Sequence[Sequence[float]]] = None,
        tol_um: float = 1.0,
        singular: float = 10.0,
    ) -> Tuple[List[List[float]], List[Tuple[float, float, float]], List[float], List[float], List[str]]: ...
    def covariance(self) -> Optional[Tuple[List[str], List[List[float]]]]: ...
    @property
    def length_unit(self) -> str: ...

class StudyPart:
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str, source: str = "<partials>") -> StudyPart: ...
    @property
    def shard(self) -> Tuple[int, int]: ...

def identify(
    robot: Robot,
    data: Dataset,
    method: str = "chain",
    terms: Optional[str] = None,
    parallel_deg: Optional[float] = None,
    refuse_moved_home: bool = False,
    cv_folds: int = 5,
    cv_seed: int = 1,
    variance_components: Optional[str] = None,
    drift: Optional[str] = None,
    drift_breaks: Optional[str] = None,
    drift_stiffness: Optional[str] = None,
) -> Calibration: ...
def simulate(
    robot: Robot,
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
) -> Tuple[Robot, Dataset, Dataset, Calibration]: ...
def plan(
    robot: Robot,
    mode: str = "sweeps",
    budget: Optional[int] = None,
    criterion: str = "i",
    seed: int = 1,
    validation_region: str = "limits",
    validation_poses: int = 200,
    iterations: int = 150,
    candidates: int = 32,
    plan_file: Optional[str] = None,
) -> Tuple[str, str, str]: ...
def iso9283_plan(
    robot: Robot,
    result: Union[None, str, Calibration] = None,
    cube: Optional[float] = None,
    centre: Optional[List[float]] = None,
    cycles: int = 30,
    tcp: Optional[str] = None,
    orientation: Optional[str] = None,
    tool: Optional[str] = None,
) -> Dict[str, Any]: ...
def iso9283_evaluate(
    robot: Robot,
    measurements: Union[str, Dataset],
    result: Union[None, str, Calibration] = None,
    commanded: Optional[str] = None,
    seed: int = 9283,
) -> Tuple[
    str,
    List[
        Tuple[
            str,
            List[str],
            List[str],
            List[int],
            List[List[float]],
            List[List[float]],
            List[List[float]],
            List[List[List[float]]],
            List[List[float]],
        ]
    ],
]: ...
def study_run(
    path: Optional[str] = None,
    json: Optional[str] = None,
    base: str = ".",
    shard: Tuple[int, int] = (0, 1),
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> StudyPart: ...
def study_merge(parts: Sequence[StudyPart]) -> Tuple[str, str]: ...
def presets() -> List[str]: ...

class StudySpec:
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str, source: str = "<shard spec>") -> StudySpec: ...
    @property
    def shard(self) -> Tuple[int, int]: ...
    @property
    def trials(self) -> int: ...
    @property
    def adaptive(self) -> bool: ...

def study_plan(path: Optional[str] = None, json: Optional[str] = None, base: str = ".", shards: int = 1) -> List[StudySpec]: ...
def run_shard(spec: StudySpec, threads: Optional[int] = None) -> StudyPart: ...
def _robot_source(robot: Robot) -> str: ...
def _dataset_state(data: Dataset) -> Tuple[str, int, List[int]]: ...
def _dataset_restore(text: str, source: str, header_line: int, lines: List[int], robot: Robot) -> Dataset: ...
def _calibration_state(cal: Calibration) -> Tuple[str, Optional[Tuple[List[str], List[float], List[List[float]]]]]: ...
def _calibration_restore(json: str, cov: Optional[Tuple[List[str], List[float], List[List[float]]]], robot: Robot) -> Calibration: ...
def calibration_predict_at(
    cal: Calibration,
    q: Sequence[Sequence[float]],
    targets: Sequence[str],
    dirs: Optional[Sequence[Sequence[float]]] = None,
    commanded: Optional[Sequence[Sequence[float]]] = None,
    times: Optional[Sequence[float]] = None,
) -> List[Tuple[float, float, float]]: ...
def calibration_joint_tables(
    cal: Calibration,
) -> List[Tuple[int, str, Tuple[float, float], bool, List[float], List[float], List[float], List[float]]]: ...
def calibration_joint_correction(cal: Calibration, joint: int, q: Sequence[float]) -> List[float]: ...
def calibration_drift(
    cal: Calibration, times: Optional[Sequence[float]] = None
) -> Optional[Tuple[Tuple[float, float], List[float], List[List[List[float]]]]]: ...
def calibration_variance_components(
    cal: Calibration,
) -> Optional[Tuple[List[Tuple[str, float, float, str, float, float]], List[List[float]], int, bool]]: ...
def calibration_export(
    cal: Calibration,
    to: str,
    csv: bool = False,
    frame: str = "tracker",
    compare_nominal: bool = False,
    parallel_deg: Optional[float] = None,
    update: Optional[str] = None,
    tip: Optional[str] = None,
) -> Tuple[str, Optional[str]]: ...
def calibration_verify_json(cal: Calibration, data: Dataset, worst: int = 5) -> Tuple[str, List[str]]: ...
def run_command(argv: Sequence[str]) -> None: ...
def study_round(spec: StudySpec, parts: Sequence[StudyPart], shards: int) -> List[StudySpec]: ...
