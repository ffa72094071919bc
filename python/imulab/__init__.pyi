# Type stubs of the imulab module (the extension _imulab and its Python wrappers). Units: s, rad/s, m/s²,
# µT, °C; quaternions [w x y z], Hamilton, sensor to earth (ENU).
import os
from typing import Any, Iterable, Literal, Optional, Sequence, Tuple, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_ESTIMATOR: str

PathLike = Union[str, os.PathLike[str]]
Array = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

class InputError(ValueError):
    """Input imulab cannot take, with where it is: file, line and column (1-based, 0 = not applicable),
    field (column or dataset name), value (the offending text), message (without the place)."""
    file: str
    line: int
    column: int
    field: str
    value: str
    message: str

class CalibrationError(RuntimeError):
    """A recording that cannot give the asked fit (too short, not still, too few poses)."""

class Recording(TypedDict, total=False):
    t: Array  # s, N
    gyr: Array  # rad/s, N×3
    acc: Array  # m/s², N×3
    temp_c: Array  # °C, N
    seq: npt.NDArray[np.uint32]
    device_time_us: npt.NDArray[np.uint64]  # µs
    mag: Array  # µT, N×3
    truth_q: Array  # [w x y z], N×4
    truth_pos: Array  # m, N×3
    movement: npt.NDArray[np.bool_]
    extra: dict[str, Array]
    rate_hz: Optional[float]  # Hz
    meta: dict[str, str]
    source: str

class Diagnostics(TypedDict):
    status: npt.NDArray[np.uint8]  # 0 ok, 1 acc_rejected, 2 skipped_nonfinite, 3 skipped_dt, 4 skipped_range
    gyr_bias: Array  # rad/s, N×3
    acc_norm_rel_error: Array  # | |a| − g | / g
    rest: npt.NDArray[np.bool_]

class Estimator:
    """An orientation estimator of imulab's registry (estimators())."""
    def __init__(self, name: str = ..., rate_hz: Optional[float] = None, *, precision: Literal["double", "float"] = "double",
                 meta: Optional[dict[str, str]] = None, **params: float) -> None: ...
    def update(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None,
               t: Optional[float] = None) -> Array:
        """One sample (rad/s, m/s², µT or None/NaN: no reading, s); returns the orientation after it, [w x y z]."""
    @overload
    def run(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None, t: Optional[ArrayLike] = None, *,
            diagnostics: Literal[False] = False) -> Array: ...
    @overload
    def run(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None, t: Optional[ArrayLike] = None, *,
            diagnostics: Literal[True]) -> Tuple[Array, Diagnostics]: ...
    def reset(self, q: Optional[ArrayLike] = None) -> None: ...
    def set_param(self, key: str, value: float) -> None: ...
    @property
    def q(self) -> Array: ...
    @property
    def params(self) -> dict[str, float]: ...
    @property
    def diagnostics(self) -> dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def precision(self) -> str: ...
    @property
    def smoother(self) -> bool: ...
    @property
    def rate_hz(self) -> Optional[float]: ...
    @property
    def notes(self) -> list[str]: ...

def estimators() -> list[dict[str, Any]]: ...
def estimator_for(data: Recording, name: str = ..., *, precision: Literal["double", "float"] = "double",
                  **params: float) -> Estimator: ...

@overload
def read(path: PathLike, dialect: Optional[str] = None, *, columns: Iterable[str] = ..., rate_hz: Optional[float] = None,
         delimiter: Optional[str] = None, calibration: Optional[PathLike] = None,
         dataframe: Literal[False] = False) -> Recording: ...
@overload
def read(path: PathLike, dialect: Optional[str] = None, *, columns: Iterable[str] = ..., rate_hz: Optional[float] = None,
         delimiter: Optional[str] = None, calibration: Optional[PathLike] = None, dataframe: Literal[True]) -> Any: ...
def write(path: PathLike, data: Recording) -> None: ...
def to_dataframe(data: Recording) -> Any: ...
def dialects() -> list[str]: ...
def scenarios() -> list[str]: ...
def models() -> list[str]: ...
def simulate(scenario: PathLike = "random-motion", model: str = "mpu6050", seed: int = 1, *, rate_hz: float = 200.0,
             duration_s: Optional[float] = None, roll_deg: Optional[float] = None, pitch_deg: Optional[float] = None,
             yaw_deg: Optional[float] = None, height_m: Optional[float] = None, accel_range_g: float = 2.0,
             gyro_range_dps: float = 250.0, dlpf: int = 0, chips: int = 1) -> Recording: ...
def stats(data: Recording) -> dict[str, Any]: ...

def evaluate(dataset: Union[PathLike, Sequence[PathLike]], estimator: str = ..., *,
             precision: Literal["double", "float"] = "double", mag: bool = False, **params: float) -> dict[str, Any]: ...
def error_angles(q_est: ArrayLike, q_ref: ArrayLike) -> dict[str, Array]:
    """Per sample: inclination_rad, heading_rad, total_rad."""
def broad_errors(q_est: ArrayLike, q_ref: ArrayLike, movement: Optional[ArrayLike] = None) -> dict[str, float]:
    """RMS in degrees: inclination_deg, heading_deg, total_deg, samples."""
def allan(data: Recording, points_per_decade: int = 10) -> dict[str, Any]: ...
def calibrate_gyro_bias(data: Recording) -> dict[str, Any]: ...
def calibrate_accel(data: Recording, method: Literal["multi-position", "three-point"] = "multi-position") -> dict[str, Any]: ...
def calibrate_temperature(data: Recording) -> dict[str, Any]: ...
