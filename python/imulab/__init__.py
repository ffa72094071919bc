"""imulab from Python: the estimators, the log readers and writers, the simulator, calibration, Allan
deviation and the BROAD benchmark of the imulab C++ libraries (the same code as the `imulab` command).

Units are SI throughout: s, rad/s, m/s², µT, °C; quaternions are [w x y z], Hamilton, sensor to earth
(ENU). See docs/python.md.
"""

from ._imulab import (  # noqa: F401  (the module's public names)
    DEFAULT_ESTIMATOR,
    CalibrationError,
    Estimator,
    InputError,
    __version__,
    allan,
    broad_errors,
    calibrate_accel,
    calibrate_gyro_bias,
    calibrate_temperature,
    dialects,
    error_angles,
    estimators,
    evaluate,
    models,
    scenarios,
    simulate,
    stats,
    write,
)
from ._imulab import read as _read


def read(path, dialect=None, *, columns=(), rate_hz=None, delimiter=None, calibration=None, dataframe=False):
    """Reads a recording (imulab CSV, another CSV in a dialect, BROAD HDF5) with imulab's log reader.

    Returns a dict of numpy arrays: t (s, N), gyr (rad/s, N×3), acc (m/s², N×3), and when the file has
    them temp_c (°C), seq, device_time_us (µs), mag (µT, N×3), truth_q ([w x y z], N×4), truth_pos
    (m, N×3), movement (bool, N); extra (name → N array); rate_hz (Hz or None); meta (str → str);
    source. With dataframe=True (needs pandas) a pandas.DataFrame indexed by t_s with one column per
    axis (gyr_x_radps, acc_x_mps2, ..., qw..qz) and the metadata in DataFrame.attrs.
    Raises imulab.InputError (file, line, column, field, value) on input it cannot take.
    """
    data = _read(path, dialect, columns=list(columns), rate_hz=rate_hz, delimiter=delimiter, calibration=calibration)
    return to_dataframe(data) if dataframe else data


_AXES = {"gyr": ("gyr_{}_radps", "xyz"), "acc": ("acc_{}_mps2", "xyz"), "mag": ("mag_{}_uT", "xyz"),
         "truth_q": ("true_q{}", "wxyz"), "truth_pos": ("true_pos_{}_m", "xyz")}


def to_dataframe(data):
    """A recording dict (read(), simulate()) as a pandas.DataFrame indexed by t_s (s): one column per
    axis with its unit in the name, the 1-D columns and the extra columns; rate_hz, meta and source in
    DataFrame.attrs."""
    import pandas as pd  # optional: only this function needs it

    columns = {}
    for key, value in data.items():
        if key in _AXES:
            name, axes = _AXES[key]
            for k, axis in enumerate(axes):
                columns[name.format(axis)] = value[:, k]
        elif key in ("temp_c", "seq", "device_time_us", "movement"):
            columns[key] = value
    columns.update(data.get("extra", {}))
    frame = pd.DataFrame(columns, index=pd.Index(data["t"], name="t_s"))
    frame.attrs.update(rate_hz=data.get("rate_hz"), meta=dict(data.get("meta", {})), source=data.get("source", ""))
    return frame


def estimator_for(data, name=DEFAULT_ESTIMATOR, *, precision="double", **params):
    """An Estimator set up for a recording dict as `imulab filter` sets it up: its rate, and from its
    metadata the sensor's delay and ranges. Then `est.run(data["gyr"], data["acc"], t=data["t"])` gives
    `imulab filter`'s orientations (with `mag=data["mag"]`, those of `imulab filter --mag`)."""
    return Estimator(name, data["rate_hz"], precision=precision, meta=data["meta"], **params)
