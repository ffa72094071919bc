"""imulab.evaluate, allan and the calibration fits against the command line and against the simulator's
truth."""
import json

import numpy as np
import pytest

import imulab
from conftest import cli, cli_json


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two simulated trials in the BROAD layout (with the truth as reference), as `imulab simulate` writes them."""
    folder = tmp_path_factory.mktemp("dataset")
    for seed in (1, 2):
        cli("simulate", "--scenario", "random-motion", "--duration", 15, "--rate", 200, "--seed", seed,
            "--out", folder / f"trial_{seed}.hdf5")
    return folder


def test_evaluate_is_eval(dataset):
    ours = imulab.evaluate(dataset, "mahony", kp=1.5)
    theirs = cli_json("eval", "--dataset", dataset, "--estimator", "mahony", "--param", "kp=1.5", "--json")
    assert ours["params"] == theirs["params"]
    assert set(ours["trials"]) == set(theirs["trials"]) == {"trial_1", "trial_2"}
    for name, e in theirs["trials"].items():
        for key in ("inclination_deg", "heading_deg", "total_deg"):
            assert ours["trials"][name][key] == e[key], (name, key)
    for key in ("inclination_deg", "heading_deg", "total_deg"):
        assert ours["mean"][key] == theirs["mean"][key], key


def test_evaluate_with_mag_is_eval_mag(dataset, tmp_path):
    trial = tmp_path / "tumble.hdf5"  # a folder of one trial, as `eval --dataset` takes it
    cli("simulate", "--scenario", "mag-tumble", "--model", "mpu9250-datasheet", "--duration", 15, "--rate", 200,
        "--seed", 2, "--out", trial)
    ours = imulab.evaluate(trial, "eskf", mag=True)
    theirs = cli_json("eval", "--dataset", tmp_path, "--estimator", "eskf", "--mag", "--json")
    assert ours["magnetometer"] and theirs["magnetometer"]
    for key in ("inclination_deg", "heading_deg", "total_deg"):
        assert ours["mean"][key] == theirs["mean"][key], key
    assert ours["mean"]["heading_deg"] != imulab.evaluate(trial, "eskf")["mean"]["heading_deg"]
    with pytest.raises(ValueError, match="no magnetometer readings"):
        imulab.evaluate(dataset / "trial_1.hdf5", "eskf", mag=True)


def test_evaluate_is_the_metric_over_the_run(dataset):
    # The benchmark's RMSE over a run is broad_errors of the estimator's output (RMS of the same angles).
    data = imulab.read(dataset / "trial_1.hdf5")
    q = imulab.Estimator("eskf", data["rate_hz"]).run(data["gyr"], data["acc"], t=data["t"])
    e = imulab.broad_errors(q, data["truth_q"], data.get("movement"))
    scored = imulab.evaluate(dataset / "trial_1.hdf5", "eskf")["trials"]["trial_1"]
    assert e["inclination_deg"] == pytest.approx(scored["inclination_deg"], rel=1e-12)
    incl = imulab.error_angles(q, data["truth_q"])["inclination_rad"]
    assert np.degrees(np.sqrt(np.nanmean(incl**2))) == pytest.approx(scored["inclination_deg"], rel=1e-12)


@pytest.fixture(scope="module")
def still_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("still") / "still.csv"
    cli("simulate", "--scenario", "static-tilt", "--duration", 150, "--rate", 100, "--seed", 5, "--out", path)
    return path


def test_allan_is_the_commands(still_log):
    ours = imulab.allan(imulab.read(still_log))
    theirs = cli_json("allan", "--in", still_log, "--json")
    assert ours["rate_hz"] == theirs["rate_hz"] and ours["still"] == theirs["stillness"]["still"]
    for sensor, name in (("gyr", "gyroscope"), ("acc", "accelerometer")):
        for k, axis in enumerate("xyz"):
            a, b = ours[sensor][k], theirs[name][axis]
            assert a["white"]["value"] == b["noise_density"]["value"]
            assert a["arw"] == b["arw_sigma_1s"] and a["floor"] == b["adev_minimum"]
            assert list(a["adev"]) == b["adev"] and list(a["tau_s"]) == b["tau_s"]


def test_gyro_bias_is_the_commands(still_log, tmp_path):
    fit = imulab.calibrate_gyro_bias(imulab.read(still_log))
    cli("calibrate", "gyro", "--in", still_log, "--out", tmp_path / "cal.json")
    theirs = json.loads((tmp_path / "cal.json").read_text())["gyroscope"]
    assert list(fit["bias_radps"]) == theirs["bias_radps"]


def test_accel_calibration_is_the_commands(tmp_path):
    log = tmp_path / "poses.csv"
    cli("simulate", "--scenario", "multi-position", "--seed", 4, "--out", log)
    fit = imulab.calibrate_accel(imulab.read(log))
    cli("calibrate", "accel", "--in", log, "--out", tmp_path / "cal.json")
    theirs = json.loads((tmp_path / "cal.json").read_text())["accelerometer"]
    assert list(fit["bias_mps2"]) == theirs["bias_mps2"]
    assert fit["correction"].tolist() == theirs["correction"]
    # The fit's residual is the chip's noise on each pose's mean, far below the raw one (its bias and scale).
    assert fit["residual_rms_mps2"] < 0.1 * fit["raw_residual_rms_mps2"]


def test_a_short_recording_is_a_calibration_error():
    with pytest.raises(imulab.CalibrationError, match="100 s|short"):
        imulab.allan(imulab.simulate("static-tilt", duration_s=10))
