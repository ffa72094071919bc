"""imulab.Estimator against `imulab filter` (the same log, the same estimator: the same numbers, bit for
bit: the orientation CSV writes shortest round-trip numbers) and against itself (run = update per
sample)."""
import numpy as np
import pytest

import imulab
from conftest import broad_trial, cli


def filter_output(log, out, estimator, *params, mag=False):
    args = ["filter", "--in", log, "--out", out, "--estimator", estimator] + (["--mag"] if mag else [])
    for p in params:
        args += ["--param", p]
    cli(*args)
    table = np.loadtxt(out, delimiter=",", skiprows=1, comments="#")
    return table[:, 0], table[:, 1:5]


@pytest.mark.parametrize("name", ["eskf", "mahony", "madgwick", "quaternion-ekf", "offline"])
def test_run_is_filter_on_a_simulated_log(sim_log, tmp_path, name):
    data = imulab.read(sim_log)
    t, q_cli = filter_output(sim_log, tmp_path / "q.csv", name)
    est = imulab.estimator_for(data, name)
    q = est.run(data["gyr"], data["acc"], t=data["t"])
    assert q.shape == (len(data["t"]), 4)
    np.testing.assert_array_equal(t, data["t"])
    np.testing.assert_array_equal(q, q_cli)


def test_run_is_filter_with_parameters_on_a_broad_trial(tmp_path):
    trial = broad_trial()
    data = imulab.read(trial)
    _, q_cli = filter_output(trial, tmp_path / "q.csv", "eskf", "acc_noise=0.5", "rest_min=2")
    q = imulab.estimator_for(data, "eskf", acc_noise=0.5, rest_min=2).run(data["gyr"], data["acc"], t=data["t"])
    np.testing.assert_array_equal(q, q_cli)


def test_every_estimator_runs_as_its_updates(sim_log):
    """run() goes through the arrays in pieces of 1024 samples: across those seams, in two calls and
    without t, it is the per-sample updates bit for bit."""
    data = imulab.read(sim_log)
    n = 2500
    assert len(data["t"]) >= n
    for info in imulab.estimators():
        name = info["name"]
        batch = imulab.Estimator(name, data["rate_hz"])
        if batch.smoother:
            continue  # its run() is the smoothed result over the whole stream, not its causal updates
        q = batch.run(data["gyr"][:n], data["acc"][:n], t=data["t"][:n])
        one = imulab.Estimator(name, data["rate_hz"])
        q1 = np.array([one.update(data["gyr"][i], data["acc"][i], t=data["t"][i])[0] for i in range(n)])
        np.testing.assert_array_equal(q, q1, err_msg=name)
        q2, diag = imulab.Estimator(name, data["rate_hz"]).run(data["gyr"][:n], data["acc"][:n], t=data["t"][:n],
                                                               diagnostics=True)
        np.testing.assert_array_equal(q, q2, err_msg=name)
        assert diag["gyr_bias"].shape == (n, 3) and diag["status"].shape == (n,)
        split = imulab.Estimator(name, data["rate_hz"])
        q3 = np.vstack([split.run(data["gyr"][:1500], data["acc"][:1500], t=data["t"][:1500]),
                        split.run(data["gyr"][1500:n], data["acc"][1500:n], t=data["t"][1500:n])])
        np.testing.assert_array_equal(q, q3, err_msg=name)
        untimed = imulab.Estimator(name, data["rate_hz"])
        q4 = np.vstack([untimed.run(data["gyr"][:1500], data["acc"][:1500]),
                        untimed.run(data["gyr"][1500:n], data["acc"][1500:n])])
        stepped = imulab.Estimator(name, data["rate_hz"])
        q5 = np.array([stepped.update(data["gyr"][i], data["acc"][i])[0] for i in range(n)])
        np.testing.assert_array_equal(q4, q5, err_msg=name)


def test_parameters_by_name_and_their_errors():
    est = imulab.Estimator("mahony", 200, kp=2.0)
    assert est.params["kp"] == 2.0
    est.set_param("kp", 0.5)
    assert est.params["kp"] == 0.5
    with pytest.raises(ValueError, match="unknown parameter 'nope'"):
        imulab.Estimator("mahony", 200, nope=1)
    with pytest.raises(ValueError, match="unknown estimator|no estimator"):
        imulab.Estimator("no-such-filter", 200)
    with pytest.raises(ValueError, match="rate_hz"):
        imulab.Estimator("mahony").run(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="N×3"):
        imulab.Estimator("mahony", 200).run(np.zeros((3, 2)), np.zeros((3, 3)))


def test_a_level_board_at_rest_stays_level():
    # Gravity on +z, no rotation: every estimator keeps the identity (up to sign) within 1e-6 (float rounding).
    n = 2000
    gyr = np.zeros((n, 3))
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))
    for info in imulab.estimators():
        q = imulab.Estimator(info["name"], 100).run(gyr, acc)
        incl = imulab.error_angles(q, np.tile([1.0, 0, 0, 0], (n, 1)))["inclination_rad"]
        assert np.nanmax(np.abs(incl[-100:])) < 1e-6, info["name"]


@pytest.fixture(scope="module")
def mag_log(tmp_path_factory):
    """A simulated MPU-9250 (the ideal chip: its readings are the true field) tumbling for 20 s at
    200 Hz, its AK8963 at 100 Hz: every second row has no reading (NaN in `mag`)."""
    path = tmp_path_factory.mktemp("mag") / "tumble.csv"
    cli("simulate", "--scenario", "mag-tumble", "--model", "mpu9250-ideal", "--duration", 20, "--rate", 200,
        "--seed", 3, "--out", path)
    return path


@pytest.mark.parametrize("name", ["eskf", "madgwick", "mahony", "offline"])
def test_run_with_mag_is_filter_mag(mag_log, tmp_path, name):
    data = imulab.read(mag_log)
    assert 0.4 < np.isnan(data["mag"][:, 0]).mean() < 0.6  # a slower magnetometer, as the log has it
    _, q_cli = filter_output(mag_log, tmp_path / "q.csv", name, mag=True)
    q = imulab.estimator_for(data, name).run(data["gyr"], data["acc"], data["mag"], t=data["t"])
    np.testing.assert_array_equal(q, q_cli)
    # The readings are used: eskf and offline take the declination the log states (the simulated field
    # is 14.4° west of true north), so without it they head to magnetic north instead; Madgwick and
    # Mahony always do, away from the true north a 6-D run keeps from its start (Mahony's kp = 0.5 has
    # turned 6–7° of the 14.4° in the 20 s).
    if name in ("eskf", "offline"):
        other = imulab.estimator_for(data, name, mag_declination=0.0).run(
            data["gyr"], data["acc"], data["mag"], t=data["t"])
    else:
        other = imulab.estimator_for(data, name).run(data["gyr"], data["acc"], t=data["t"])
    heading = imulab.error_angles(q, other)["heading_rad"]
    assert np.degrees(heading[-200:]).min() > 5.0, "the readings or the declination changed nothing"


def test_update_with_mag_is_run_and_the_learnt_field_is_the_true_one(mag_log):
    data = imulab.read(mag_log)
    n = 1500
    g, a, m, t = data["gyr"][:n], data["acc"][:n], data["mag"][:n], data["t"][:n]
    q, diag = imulab.Estimator("eskf", data["rate_hz"]).run(g, a, m, t=t, diagnostics=True)
    one = imulab.Estimator("eskf", data["rate_hz"])
    q1 = np.array([one.update(g[i], a[i], m[i], t=t[i])[0] for i in range(n)])
    np.testing.assert_array_equal(q, q1)
    # The ideal chip reads the true field: the learnt norm is its strength, the learnt dip its angle
    # below the horizontal in the true earth frame (ENU: down is −z), to the low-pass's rounding.
    true_s = np.column_stack([data["extra"][f"true_mag_{k}_uT"] for k in "xyz"])[n - 1]
    w, x, y, z = data["truth_q"][n - 1]
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    true_e = rot @ true_s
    dip = np.degrees(np.arctan2(-true_e[2], np.hypot(true_e[0], true_e[1])))
    assert diag["mag_norm_uT"][-1] == pytest.approx(np.linalg.norm(true_s), rel=1e-6)
    assert diag["mag_dip_deg"][-1] == pytest.approx(dip, abs=0.05)
    assert not diag["mag_disturbed"].any()
    with pytest.raises(ValueError, match="times go as t="):
        imulab.Estimator("eskf", data["rate_hz"]).run(g, a, t)  # the times where the readings go
    with pytest.raises(ValueError, match="mag 1400"):
        imulab.Estimator("eskf", data["rate_hz"]).run(g, a, m[:1400], t=t)
