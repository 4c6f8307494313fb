"""Type stub of hexcal's Python API (the implementation: __init__.py and the
native module hexcal._native)."""

import os
from typing import Any, Dict, Iterable, List, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
# A built-in method's name, or a method file's path.
Method = Union[Literal["m1", "m2", "m2-distance", "m3"], str, os.PathLike[str]]
Weights = Literal["paper", "none"]
Route = Literal["auto", "general"]
Loss = Literal["huber", "cauchy"]
Device = Literal["cmm", "laser-tracker", "mocap"]
Units = Literal["mm", "cm", "m"]
Angles = Literal["deg", "rad"]
Euler = Literal["zyx", "xyz-fixed"]
Errors = Literal["raise", "nan"]
Poses = npt.ArrayLike  # (N, 6) x, y, z, rz, ry, rx (mm, deg) or (N, 4, 4)
Data = Union[PathLike, Mapping[str, npt.ArrayLike], Any]  # file, dict of columns, DataFrame

__version__: str
__all__ = [
    "HexcalError",
    "HexcalOSError",
    "HexcalFileNotFoundError",
    "HexcalWarning",
    "Robot",
    "Calibration",
    "LabelledMatrix",
    "simulate",
    "random_poses",
    "calibrate",
    "observe",
    "plan",
    "validate",
    "predict",
    "join",
    "method_toml",
    "pose_matrices",
    "__version__",
]

class HexcalError(ValueError):
    """An error with the command line's one-line message."""

class HexcalOSError(OSError, HexcalError): ...
class HexcalFileNotFoundError(FileNotFoundError, HexcalOSError): ...

class HexcalWarning(UserWarning):
    """A result hexcal does not trust: a failed sanity gate."""

class LabelledMatrix(np.ndarray):
    names: List[str]
    def __new__(cls, values: np.ndarray, names: Sequence[str]) -> LabelledMatrix: ...
    def entry(self, row: str, column: str) -> float: ...
    def to_frame(self) -> Any: ...

class Robot:
    def __init__(self, native: Any) -> None: ...
    @staticmethod
    def load(path: PathLike) -> Robot: ...
    @staticmethod
    def example() -> Robot: ...
    @staticmethod
    def from_toml(text: str) -> Robot: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Robot: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def to_toml(self) -> str: ...
    def save(self, path: PathLike) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def params(self) -> Dict[str, float]: ...
    @property
    def home(self) -> np.ndarray: ...
    def with_params(self, values: Mapping[str, float]) -> Robot: ...
    def ik(self, poses: Poses, errors: Errors = "raise") -> np.ndarray: ...
    def fk(
        self,
        legs: npt.ArrayLike,
        start: Optional[Poses] = None,
        track: bool = False,
        errors: Errors = "raise",
        threads: Optional[int] = None,
    ) -> np.ndarray: ...
    def fk_all(self, legs: npt.ArrayLike, start: Optional[Poses] = None) -> List[Dict[str, Any]]: ...

class Calibration:
    def __init__(self, native: Any) -> None: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def params(self) -> Dict[str, float]: ...
    @property
    def std(self) -> Dict[str, float]: ...
    @property
    def rank(self) -> int: ...
    @property
    def unknowns(self) -> List[str]: ...
    @property
    def not_identifiable(self) -> List[Dict[str, Any]]: ...
    @property
    def covariance(self) -> Optional[LabelledMatrix]: ...
    @property
    def residuals(self) -> np.ndarray: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def status(self) -> str: ...
    @property
    def notes(self) -> List[Dict[str, Any]]: ...
    @property
    def run_id(self) -> str: ...
    @property
    def s2(self) -> float: ...
    def report(self) -> Dict[str, Any]: ...
    def table(self) -> str: ...
    def to_html(self, path: PathLike) -> None: ...

def pose_matrices(poses: Poses) -> np.ndarray: ...
def random_poses(robot: Robot, count: int, seed: int = 1) -> np.ndarray: ...
def simulate(
    robot: Robot,
    poses: Poses,
    method: Optional[Method] = "m1",
    noise: Weights = "paper",
    seed: int = 1,
    per_experiment: int = 8,
    device: Optional[Device] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
) -> Any: ...
def calibrate(
    robot: Robot,
    data: Data,
    method: Method = "m1",
    free: Iterable[str] = (),
    fix: Iterable[str] = (),
    reject: Optional[float] = None,
    loss: Optional[Loss] = None,
    loss_scale: float = 3.0,
    max_reject: float = 0.2,
    weights: Weights = "paper",
    device: Optional[Device] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
    prior: Optional[PathLike] = None,
    route: Route = "auto",
    ujoint_defects: bool = True,
    max_iterations: int = 200,
    max_s2: float = 25.0,
    max_change: float = 10.0,
    restarts: int = 0,
    seed: int = 1,
    units: Optional[Units] = None,
    angles: Optional[Angles] = None,
    euler: Optional[Euler] = None,
) -> Calibration: ...
def observe(
    robot: Robot,
    method: Method = "m1",
    data: Optional[Data] = None,
    free: Iterable[str] = (),
    fix: Iterable[str] = (),
    weights: Weights = "paper",
    device: Optional[Device] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
    prior: Optional[PathLike] = None,
    route: Route = "auto",
    ujoint_defects: bool = True,
    count: int = 60,
    per_experiment: int = 8,
    seed: int = 1,
    units: Optional[Units] = None,
    angles: Optional[Angles] = None,
    euler: Optional[Euler] = None,
) -> Dict[str, Any]: ...
def plan(
    robot: Robot,
    method: Method,
    count: int,
    candidates: int = 10000,
    seed: int = 1,
    margin: float = 2.0,
    angle_margin: float = 0.5,
    criterion: Literal["d", "i", "g"] = "d",
    at: Optional[Poses] = None,
    grid: int = 5,
    frame: Literal["base", "device", "target"] = "base",
) -> np.ndarray: ...
def validate(
    nominal: Robot,
    calibrated: Robot,
    data: Data,
    reidentify_targets: bool = True,
    units: Optional[Units] = None,
    angles: Optional[Angles] = None,
    euler: Optional[Euler] = None,
    method: Optional[Method] = None,
) -> Dict[str, Any]: ...
def predict(
    robot: Robot,
    method: Method,
    poses: Poses,
    at: Optional[Poses] = None,
    grid: int = 5,
    frame: Literal["base", "device", "target"] = "base",
    tool: Sequence[float] = (0.0, 0.0, 0.0),
) -> Dict[str, Any]: ...
def join(
    legs: Union[str, os.PathLike],
    points: Union[str, os.PathLike],
    out: Optional[Union[str, os.PathLike]] = None,
    robot: Optional[Robot] = None,
    allow_missing: bool = False,
    units: Optional[Units] = None,
    decimal: Optional[Literal["point", "comma"]] = None,
) -> str: ...
def method_toml(name: str) -> str: ...
