"""hexcal: kinematic calibration of Gough-Stewart platforms (hexapods).

The same engine as the ``hexcal`` command line, with numpy arrays in and
out::

    import hexcal
    robot = hexcal.Robot.example()
    legs = robot.ik(poses)                # (N, 6) x, y, z, rz, ry, rx -> (N, 6)
    data = hexcal.simulate(actual, poses, method="m1", seed=1)
    cal = hexcal.calibrate(robot, data, method="m1")
    print(cal.std)

Poses are x, y, z (mm), rz, ry, rx (deg) with R = Rz(rz) Ry(ry) Rx(rx), or
4x4 homogeneous matrices. Measurement data use the column names of
hexcal's measurement files (docs/formats.md): ``L1..L6``,
``phi1.1..phi6.2``, ``x, y, z, rz, ry, rx``, ``p1.x, ...``,
``experiment``, ``pose_id``. Errors raise :class:`HexcalError` (a
``ValueError``) with the command line's one-line message.
"""

from __future__ import annotations

import json
import os
import warnings as _warnings
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import HexcalError


class HexcalOSError(OSError, HexcalError):
    """The operating system refused to read or write a file (also a
    :class:`HexcalError`): ``errno`` and ``filename`` are set."""


class HexcalFileNotFoundError(FileNotFoundError, HexcalOSError):
    """A file that is not there (a :class:`FileNotFoundError`, an
    :class:`OSError` and a :class:`HexcalError`)."""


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
    "join",
    "predict",
    "method_toml",
    "pose_matrices",
    "__version__",
]

__version__ = _native.__version__


class HexcalWarning(UserWarning):
    """A result that hexcal does not trust: a failed sanity gate."""


class LabelledMatrix(np.ndarray):
    """A square numpy array whose rows and columns are named (``.names``)."""

    names: List[str]

    def __new__(cls, values: np.ndarray, names: Sequence[str]) -> "LabelledMatrix":
        obj = np.asarray(values, dtype=float).view(cls)
        obj.names = list(names)
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        self.names = getattr(obj, "names", [])

    def entry(self, row: str, column: str) -> float:
        """The entry of two named parameters."""
        return float(self[self.names.index(row), self.names.index(column)])

    def to_frame(self):
        """A pandas DataFrame with the names as index and columns."""
        import pandas as pd

        return pd.DataFrame(np.asarray(self), index=self.names, columns=self.names)


PathLike = Union[str, "os.PathLike[str]"]


def _pose_rows(poses: Any, what: str = "poses") -> np.ndarray:
    """Poses as an (N, 6) float array: from (N, 6), (6,), (N, 4, 4) or (4, 4)."""
    a = np.asarray(poses, dtype=float)
    if a.ndim == 1 and a.shape == (6,):
        a = a[None, :]
    if a.ndim == 2 and a.shape == (4, 4):
        a = a[None, :, :]
    if a.ndim == 3 and a.shape[1:] == (4, 4):
        return _matrices_to_rows(a)
    if a.ndim != 2 or a.shape[1] != 6:
        raise HexcalError(
            f"{what}: expected an array of shape (N, 6) (x, y, z, rz, ry, rx) "
            f"or (N, 4, 4) (homogeneous matrices), found {a.shape}"
        )
    return np.ascontiguousarray(a)


def _matrices_to_rows(m: np.ndarray) -> np.ndarray:
    """(N, 4, 4) homogeneous matrices to x, y, z, rz, ry, rx (mm, deg)."""
    r = m[:, :3, :3]
    bad = ~np.all(np.isclose(np.einsum("nij,nkj->nik", r, r), np.eye(3), atol=1e-6), axis=(1, 2))
    bad |= ~np.isclose(np.linalg.det(r), 1.0, atol=1e-6)
    bad |= ~np.all(np.isclose(m[:, 3, :], [0.0, 0.0, 0.0, 1.0]), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise HexcalError(f"poses: matrix {k} is not a rigid transform (rotation part not orthonormal, or last row not 0 0 0 1)")
    ry = np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0))
    rz = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    rx = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    return np.ascontiguousarray(
        np.column_stack([m[:, 0, 3], m[:, 1, 3], m[:, 2, 3], np.degrees(rz), np.degrees(ry), np.degrees(rx)])
    )


def pose_matrices(poses: Any) -> np.ndarray:
    """(N, 6) poses (x, y, z, rz, ry, rx; mm, deg) as (N, 4, 4) matrices."""
    p = _pose_rows(poses)
    z, y, x = (np.radians(p[:, k]) for k in (3, 4, 5))
    cz, sz, cy, sy, cx, sx = np.cos(z), np.sin(z), np.cos(y), np.sin(y), np.cos(x), np.sin(x)
    m = np.zeros((len(p), 4, 4))
    m[:, 0, 0] = cz * cy
    m[:, 0, 1] = cz * sy * sx - sz * cx
    m[:, 0, 2] = cz * sy * cx + sz * sx
    m[:, 1, 0] = sz * cy
    m[:, 1, 1] = sz * sy * sx + cz * cx
    m[:, 1, 2] = sz * sy * cx - cz * sx
    m[:, 2, 0] = -sy
    m[:, 2, 1] = cy * sx
    m[:, 2, 2] = cy * cx
    m[:, :3, 3] = p[:, :3]
    m[:, 3, 3] = 1.0
    return m


class Robot:
    """A Gough-Stewart platform, as a robot file (``hexcal-robot/1``) holds it.

    ``Robot.load(path)``, ``Robot.example()``, ``Robot.from_dict(d)``;
    ``robot.params`` is a dict of every named parameter in file units (mm,
    deg, 1).
    """

    __slots__ = ("_r",)

    def __init__(self, native: "_native.Robot"):
        self._r = native

    @staticmethod
    def load(path: PathLike) -> "Robot":
        """Read a robot file."""
        return Robot(_native.Robot.load(os.fspath(path)))

    @staticmethod
    def example() -> "Robot":
        """The built-in example robot (``hexcal example-robot``)."""
        return Robot(_native.Robot.example())

    @staticmethod
    def from_toml(text: str) -> "Robot":
        """A robot from the text of a robot file."""
        return Robot(_native.Robot.from_toml(text))

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> "Robot":
        """A robot from the tables of a robot file as a dict (the structure
        ``tomllib`` reads from a robot file, or :meth:`to_dict` returns)."""
        return Robot(_native.Robot.from_toml(_toml_text(d), "<dict>"))

    def to_dict(self) -> Dict[str, Any]:
        """The robot file's tables as a dict (inverse of :meth:`from_dict`)."""
        try:
            import tomllib
        except ImportError:  # Python < 3.11
            import tomli as tomllib

        return tomllib.loads(self.to_toml())

    def to_toml(self) -> str:
        """The robot file's text."""
        return self._r.to_toml()

    def save(self, path: PathLike) -> None:
        """Write the robot file (atomically)."""
        self._r.save(os.fspath(path))

    @property
    def name(self) -> str:
        """The robot's name."""
        return self._r.name

    @property
    def params(self) -> Dict[str, float]:
        """Every named parameter in file units (``a1.x`` mm, ``ra1.ax`` deg, ...)."""
        return self._r.params

    @property
    def home(self) -> np.ndarray:
        """The home pose (x, y, z, rz, ry, rx)."""
        return np.array(self._r.home)

    def with_params(self, values: Mapping[str, float]) -> "Robot":
        """A copy with these parameters changed (file units)."""
        return Robot(self._r.with_params(dict(values)))

    def ik(self, poses: Any, errors: str = "raise") -> np.ndarray:
        """Leg readings (N, 6) at poses (N, 6) or (N, 4, 4), as the sensors
        report them (through the robot's sensor maps). An unreachable pose
        raises HexcalError naming its row, or gives a NaN row with
        ``errors="nan"``. Releases the GIL."""
        return self._r._ik(_pose_rows(poses), errors)

    def fk(
        self,
        legs: Any,
        start: Any = None,
        track: bool = False,
        errors: str = "raise",
        threads: Optional[int] = None,
    ) -> np.ndarray:
        """Poses (N, 6) from leg readings (N, 6), by Newton's method.

        ``start``: one pose per row, or one pose with ``track=True``;
        default: the home pose for every row (or the first with ``track``).
        ``track=True`` starts each row from the previous solution.
        ``threads`` limits the worker threads of this call. Releases the GIL.
        """
        legs_a = np.ascontiguousarray(np.asarray(legs, dtype=float))
        if legs_a.ndim == 1:
            legs_a = legs_a[None, :]
        if legs_a.ndim != 2 or legs_a.shape[1] != 6:
            raise HexcalError(f"legs: expected an array of shape (N, 6), found {legs_a.shape}")
        s = None if start is None else _pose_rows(start, "start")
        return self._r._fk(legs_a, s, track, errors, threads)

    def fk_all(self, legs: Any, start: Any = None) -> List[Dict[str, Any]]:
        """Every real forward-kinematics solution (every assembly mode) of
        each row of leg readings (N, 6), as ``hexcal fk --all``: per row a
        dict with ``poses`` (n, 6) nearest home first, ``det_sign``,
        ``newton`` (the one Newton reaches from home, or from the row's
        ``start`` pose) and ``within_limits`` per solution, and the counts
        ``real``, ``complex``, ``at_infinity``, ``singular``,
        ``unclassified`` and ``certified``. Releases the GIL."""
        legs_a = np.ascontiguousarray(np.asarray(legs, dtype=float))
        if legs_a.ndim == 1:
            legs_a = legs_a[None, :]
        if legs_a.ndim != 2 or legs_a.shape[1] != 6:
            raise HexcalError(f"legs: expected an array of shape (N, 6), found {legs_a.shape}")
        s = None if start is None else _pose_rows(start, "start")
        return list(self._r._fk_all(legs_a, s))

    def __repr__(self) -> str:
        return repr(self._r)


def _toml_text(d: Mapping[str, Any]) -> str:
    """A robot-file dict as TOML text (tables, arrays, numbers, strings)."""
    lines: List[str] = []

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float, np.integer, np.floating)):
            return repr(float(v)) if isinstance(v, (float, np.floating)) else str(int(v))
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple, np.ndarray)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, Mapping):
            return "{" + ", ".join(f"{json.dumps(str(k))} = {value(x)}" for k, x in v.items()) + "}"
        raise HexcalError(f"from_dict: cannot write a value of type {type(v).__name__}")

    def table(prefix: str, t: Mapping[str, Any]) -> None:
        scalars = [(k, v) for k, v in t.items() if not isinstance(v, Mapping) and not _is_table_array(v)]
        if prefix:
            lines.append(f"[{prefix}]")
        lines.extend(f"{json.dumps(str(k))} = {value(v)}" for k, v in scalars)
        for k, v in t.items():
            name = f"{prefix}.{json.dumps(str(k))}" if prefix else json.dumps(str(k))
            if isinstance(v, Mapping):
                table(name, v)
            elif _is_table_array(v):
                for item in v:
                    lines.append(f"[[{name}]]")
                    lines.extend(f"{json.dumps(str(a))} = {value(b)}" for a, b in item.items())

    table("", d)
    return "\n".join(lines) + "\n"


def _is_table_array(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _columns(data: Any) -> Dict[str, Any]:
    """Keyword arguments naming measurement data: a path, or columns."""
    if isinstance(data, (str, os.PathLike)):
        return {"path": os.fspath(data)}
    if hasattr(data, "columns") and hasattr(data, "to_numpy"):  # a pandas DataFrame
        items = [(str(c), data[c].to_numpy()) for c in data.columns]
    elif isinstance(data, Mapping):
        items = list(data.items())
    else:
        raise HexcalError(
            "data: expected a measurement file path, a dict of column arrays or a pandas DataFrame, "
            f"found {type(data).__name__}"
        )
    cols = []
    for name, v in items:
        a = np.asarray(v)
        if a.ndim != 1:
            raise HexcalError(f"data: column '{name}' must be one-dimensional, found shape {a.shape}")
        try:
            cols.append((str(name), np.ascontiguousarray(a, dtype=float)))
        except (TypeError, ValueError):
            raise HexcalError(f"data: column '{name}' is not numeric") from None
    return {"columns": cols}


def _frame_or_dict(names: List[str], rows: np.ndarray):
    out = {n: rows[:, j].copy() for j, n in enumerate(names)}
    for n in ("experiment", "pose_id"):
        if n in out:
            out[n] = out[n].astype(np.int64)
    try:
        import pandas as pd
    except ImportError:
        return out
    return pd.DataFrame(out)


def _sigmas(device, sigma_leg, sigma_encoder, sigma_device, sigma_point) -> Dict[str, Any]:
    return {
        "device": device,
        "leg": sigma_leg,
        "encoder": sigma_encoder,
        "device_sigma": sigma_device,
        "point": sigma_point,
    }


def simulate(
    robot: Robot,
    poses: Any,
    method: Optional[str] = "m1",
    noise: str = "paper",
    seed: int = 1,
    per_experiment: int = 8,
    device: Optional[str] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
):
    """The measurements ``robot`` (the actual robot) gives at ``poses``
    (``hexcal simulate``): a pandas DataFrame when pandas is installed, else
    a dict of arrays, with the measurement-file column names of ``method``
    (every column with ``method=None``). ``noise`` is "paper" or "none";
    ``sigma_*`` override its standard deviations (mm, deg)."""
    names, rows, replaced = _native.simulate(
        robot._r,
        _pose_rows(poses),
        method=None if method is None else os.fspath(method),
        noise=noise,
        seed=seed,
        per_experiment=per_experiment,
        sigmas=_sigmas(device, sigma_leg, sigma_encoder, sigma_device, sigma_point),
    )
    if replaced:
        _warnings.warn(
            f"poses {replaced} could not be moved onto their experiments' locks; random poses replace them",
            HexcalWarning,
            stacklevel=2,
        )
    return _frame_or_dict(names, rows)


def random_poses(robot: Robot, count: int, seed: int = 1) -> np.ndarray:
    """``count`` reachable poses uniform in the workspace box (``hexcal poses``)."""
    return _native.random_poses(robot._r, count, seed)


class Calibration:
    """The result of :func:`calibrate`.

    ``status`` is "trusted", "untrusted" (a sanity gate failed: see
    ``warnings``) or "rank_deficient" (some unknowns were held), as the
    command line's exit statuses 0, 3 and 4.
    """

    def __init__(self, native: "_native.Calibration"):
        self._c = native
        self._robot = Robot(native.robot)
        self._report_cache: Optional[Dict[str, Any]] = None

    @property
    def _report(self) -> Dict[str, Any]:
        """The JSON report, built on first use (it evaluates the predicted
        accuracy over the workspace)."""
        if self._report_cache is None:
            self._report_cache = json.loads(self._c.report_json())
        return self._report_cache

    @property
    def robot(self) -> Robot:
        """The calibrated robot."""
        return self._robot

    @property
    def params(self) -> Dict[str, float]:
        """Every named parameter's calibrated value (file units)."""
        return dict(self._c.params)

    @property
    def std(self) -> Dict[str, float]:
        """Standard deviation of every identified parameter (file units)."""
        return dict(self._c.std)

    @property
    def rank(self) -> int:
        """Rank of the identification Jacobian at the solution."""
        return int(self._c.rank)

    @property
    def unknowns(self) -> List[str]:
        """The unknowns of the fit (their count is the report's ``unknowns``)."""
        return list(self._c.unknowns)

    @property
    def not_identifiable(self) -> List[Dict[str, Any]]:
        """Unknowns the data cannot identify, each with the group it is tied to."""
        return list(self._report["not_identifiable_at_start"]) + list(
            self._report["observability"].get("not_identifiable", [])
        )

    @property
    def covariance(self) -> Optional[LabelledMatrix]:
        """Covariance of the parameters that move (file units), rows and
        columns named by ``.names``; None when singular."""
        parts = self._c.covariance_parts()
        return None if parts is None else LabelledMatrix(parts[1], parts[0])

    @property
    def residuals(self) -> np.ndarray:
        """Unweighted residuals at the solution, one row per configuration
        (what each column is: ``report()["residual_rows"]``)."""
        return self._c.residual_array()

    @property
    def warnings(self) -> List[str]:
        """Why not to trust the result (empty when every gate passed)."""
        out = []
        for message, causes in self._c.gate_warnings:
            text = message
            if causes:
                text += " (likely causes: " + "; ".join(causes) + ")"
            out.append(text)
        return out

    @property
    def status(self) -> str:
        """"trusted", "untrusted" or "rank_deficient": the report's
        ``verdict`` (exit statuses 0, 3 and 4). The calibrated robot file
        records "untrusted" for both of the last two."""
        return str(self._c.status)

    @property
    def notes(self) -> List[Dict[str, Any]]:
        """Remarks that are no reason for distrust: dicts with ``kind``,
        ``parameter`` (where one applies) and ``message``."""
        out = []
        for kind, parameter, message in self._c.notes:
            n: Dict[str, Any] = {"kind": kind}
            if parameter is not None:
                n["parameter"] = parameter
            n["message"] = message
            out.append(n)
        return out

    @property
    def run_id(self) -> str:
        """Deterministic id of the inputs, options and hexcal's version."""
        return str(self._c.run_id)

    @property
    def s2(self) -> float:
        """Residual variance factor (about 1 when the noise model is right)."""
        return float(self._c.s2)

    def report(self) -> Dict[str, Any]:
        """The JSON report (``hexcal calibrate --report``) as a dict."""
        return json.loads(self._c.report_json())

    def table(self) -> str:
        """The table ``hexcal calibrate`` prints."""
        return self._c.table()

    def to_html(self, path: PathLike) -> None:
        """Write the HTML report (``hexcal calibrate --html``)."""
        self._c.to_html(os.fspath(path))

    def __repr__(self) -> str:
        r = self._report
        return (
            f"Calibration({r['method']}, {self.status}, rank {r['rank']}/{r['unknowns']}, "
            f"RMS {r['rms_residual_mm']:.4g} mm, s2 {r['s2']:.3g})"
        )


def _calibration_args(
    method, route, free, fix, ujoint_defects, weights, sigmas, prior, seed, *,
    reject=None, loss=None, loss_scale=3.0, max_reject=0.2, max_s2=25.0, max_change=10.0,
    max_iterations=200, restarts=0,
) -> Dict[str, Any]:
    """The options of ``calibrate`` and ``observe`` as the native module
    takes them; those after ``seed`` (the solve's and the gates') default
    to ``calibrate``'s defaults, which ``observe`` does not use."""
    return {
        "method": os.fspath(method),
        "route": route,
        "free": list(free),
        "fix": list(fix),
        "ujoint_defects": ujoint_defects,
        "weights": weights,
        "sigmas": sigmas,
        "reject": reject,
        "loss": loss,
        "loss_scale": loss_scale,
        "max_reject": max_reject,
        "prior": None if prior is None else os.fspath(prior),
        "max_s2": max_s2,
        "max_change": max_change,
        "max_iterations": max_iterations,
        "restarts": restarts,
        "seed": seed,
    }


def calibrate(
    robot: Robot,
    data: Any,
    method: str = "m1",
    free: Iterable[str] = (),
    fix: Iterable[str] = (),
    reject: Optional[float] = None,
    loss: Optional[str] = None,
    loss_scale: float = 3.0,
    max_reject: float = 0.2,
    weights: str = "paper",
    device: Optional[str] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
    prior: Optional[PathLike] = None,
    route: str = "auto",
    ujoint_defects: bool = True,
    max_iterations: int = 200,
    max_s2: float = 25.0,
    max_change: float = 10.0,
    restarts: int = 0,
    seed: int = 1,
    units: Optional[str] = None,
    angles: Optional[str] = None,
    euler: Optional[str] = None,
) -> Calibration:
    """Calibrate ``robot`` (nominal parameters, the start) on ``data`` (a
    measurement file path, a dict of arrays or a DataFrame with the
    measurement-file column names), as ``hexcal calibrate`` does.

    ``method``: "m1", "m2", "m2-distance", "m3" or a method file's path.
    ``free``/``fix``: parameter names or globs ("gain*", "a*.z").
    ``units``/``angles``/``euler``: the data's conventions (mm|cm|m,
    deg|rad, zyx|xyz-fixed). A failed sanity gate emits a
    :class:`HexcalWarning` and sets ``status``.
    """
    args = _calibration_args(
        method, route, free, fix, ujoint_defects, weights,
        _sigmas(device, sigma_leg, sigma_encoder, sigma_device, sigma_point), prior, seed,
        reject=reject, loss=loss, loss_scale=loss_scale, max_reject=max_reject, max_s2=max_s2,
        max_change=max_change, max_iterations=max_iterations, restarts=restarts,
    )
    native = _native.calibrate(robot._r, args, units=units, angles=angles, euler=euler, **_columns(data))
    cal = Calibration(native)
    for w in native.data_warnings:
        _warnings.warn(w, HexcalWarning, stacklevel=2)
    for w in cal.warnings:
        _warnings.warn(w, HexcalWarning, stacklevel=2)
    return cal


def observe(
    robot: Robot,
    method: PathLike = "m1",
    data: Any = None,
    free: Iterable[str] = (),
    fix: Iterable[str] = (),
    weights: str = "paper",
    device: Optional[str] = None,
    sigma_leg: Optional[float] = None,
    sigma_encoder: Optional[float] = None,
    sigma_device: Optional[float] = None,
    sigma_point: Optional[float] = None,
    prior: Optional[PathLike] = None,
    route: str = "auto",
    ujoint_defects: bool = True,
    count: int = 60,
    per_experiment: int = 8,
    seed: int = 1,
    units: Optional[str] = None,
    angles: Optional[str] = None,
    euler: Optional[str] = None,
) -> Dict[str, Any]:
    """What ``method`` can identify on ``robot`` at its file's parameters,
    as ``hexcal observe`` does: on ``data`` (as in :func:`calibrate`), or
    without data on ``count`` drawn reachable configurations with exact
    readings (seed ``seed``). Returns the report of ``hexcal observe
    --report``: ``rank``, ``parameters``, ``unknowns``,
    ``not_identifiable`` (each with the unknowns it is tied to),
    ``condition_number`` and the singular values.
    """
    args = _calibration_args(
        method, route, free, fix, ujoint_defects, weights,
        _sigmas(device, sigma_leg, sigma_encoder, sigma_device, sigma_point), prior, seed,
    )
    where = {} if data is None else _columns(data)
    text = _native.observe(
        robot._r, args, units=units, angles=angles, euler=euler,
        count=count, per_experiment=per_experiment, seed=seed, **where,
    )
    return json.loads(text)


def plan(
    robot: Robot,
    method: str,
    count: int,
    candidates: int = 10000,
    seed: int = 1,
    margin: float = 2.0,
    angle_margin: float = 0.5,
    criterion: str = "d",
    at: Any = None,
    grid: int = 5,
    frame: str = "base",
) -> np.ndarray:
    """Planned poses (count, 6) for ``method`` (``hexcal plan``): chosen
    among ``candidates`` reachable poses that keep ``margin`` % of each
    stroke and ``angle_margin`` deg from each joint limit, by DETMAX
    (``criterion`` "d"), then with "i" or "g" to lower the mean or the
    maximum predicted pose variance over ``at`` (rows ``x, y, z, rz, ry,
    rx``; default the workspace grid of ``grid`` points per axis) in
    ``frame`` ("base", "device" or "target")."""
    return _native.plan(
        robot._r,
        os.fspath(method),
        count,
        candidates,
        seed,
        margin,
        angle_margin,
        criterion,
        None if at is None else np.ascontiguousarray(at, dtype=float),
        grid,
        frame,
    )


def validate(
    nominal: Robot,
    calibrated: Robot,
    data: Any,
    reidentify_targets: bool = True,
    units: Optional[str] = None,
    angles: Optional[str] = None,
    euler: Optional[str] = None,
    method: Optional[Union[str, os.PathLike]] = None,
) -> Dict[str, Any]:
    """Forward kinematics from held-out leg readings against the device's
    poses, for both robots (``hexcal validate --report``), as a dict:
    ``carried_over`` (target frames from the robots) and, with
    ``reidentify_targets``, ``targets_reidentified`` (target frames fitted
    to this data for both robots). With a ``points`` ``method`` (a method
    file of reflectors), each reflector's predicted position against the
    measured one (``hexcal validate --method``)."""
    text = _native.validate(
        nominal._r,
        calibrated._r,
        reidentify_targets,
        units=units,
        angles=angles,
        euler=euler,
        method=None if method is None else os.fspath(method),
        **_columns(data),
    )
    return json.loads(text)


def predict(
    robot: Robot,
    method: Union[str, os.PathLike],
    poses: Any,
    at: Any = None,
    grid: int = 5,
    frame: str = "base",
    tool: Sequence[float] = (0.0, 0.0, 0.0),
) -> Dict[str, Any]:
    """The pose accuracy a calibration with ``method`` at ``poses`` (rows
    ``x, y, z, rz, ry, rx``) leaves, before measuring (``hexcal predict
    --report``), as a dict: over the ``at`` poses, or the workspace grid
    of ``grid`` points per axis; ``frame`` "base", "device" or "target"; ``tool``
    the point (platform frame, mm) whose position error is given."""
    text = _native.predict(
        robot._r,
        os.fspath(method),
        np.ascontiguousarray(poses, dtype=float),
        None if at is None else np.ascontiguousarray(at, dtype=float),
        grid,
        frame,
        tuple(float(t) for t in tool),
    )
    return json.loads(text)


def join(
    legs: Union[str, os.PathLike],
    points: Union[str, os.PathLike],
    out: Optional[Union[str, os.PathLike]] = None,
    robot: Optional[Robot] = None,
    allow_missing: bool = False,
    units: Optional[str] = None,
    decimal: Optional[str] = None,
) -> str:
    """A controller's leg log and a tracker's long table of sightings joined
    into one measurement file (``hexcal join``): returns its text, and
    writes it to ``out`` when given. ``robot`` fixes the number of
    reflectors; ``units`` is the sightings' length unit, ``decimal``
    ``"point"`` or ``"comma"`` (default: comma in ';'-delimited files)."""
    return _native.join(
        os.fspath(legs),
        os.fspath(points),
        out=None if out is None else os.fspath(out),
        robot=None if robot is None else robot._r,
        allow_missing=allow_missing,
        units=units,
        decimal=decimal,
    )


def method_toml(name: str) -> str:
    """A built-in method as the text of a method file (``hexcal method show``)."""
    return _native.method_toml(name)
