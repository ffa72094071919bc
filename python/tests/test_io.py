"""imulab.read/write/simulate/stats against the command line: the same reader, writers, simulator and
statistics give the same numbers (bit for bit, except time written to the µs where a text log rounds)."""
import numpy as np
import pytest

import imulab
from conftest import broad_trial, cli, cli_json


def test_version_is_the_commands():
    assert cli("--version").strip() == f"imulab {imulab.__version__}"


def test_read_is_what_info_reports(sim_log):
    data = imulab.read(sim_log)
    info = cli_json("info", "--json", sim_log)
    assert len(data["t"]) == info["samples"]
    assert data["gyr"].shape == (info["samples"], 3) and data["acc"].shape == (info["samples"], 3)
    assert data["meta"] == info["metadata"]
    st = imulab.stats(data)
    for key in ("samples", "duration_s", "rate_hz", "nominal_rate_hz", "dt_s", "gaps", "missing_samples",
                "acc_mps2", "gyr_radps", "ground_truth"):
        assert st[key] == info[key], key
    # The min and max are the arrays' own.
    assert st["acc_mps2"]["x"]["min"] == data["acc"][:, 0].min()
    assert st["gyr_radps"]["z"]["max"] == data["gyr"][:, 2].max()


def test_read_a_broad_trial_is_what_info_reports():
    trial = broad_trial()
    data = imulab.read(trial)
    info = cli_json("info", "--json", trial)
    assert data["rate_hz"] == info["nominal_rate_hz"]
    assert data["truth_q"].shape == (info["samples"], 4)
    assert int(data["movement"].sum()) == info["movement_samples"]
    assert int(np.isfinite(data["truth_q"][:, 0]).sum()) == info["ground_truth"]["valid_samples"]
    assert imulab.stats(data)["gyr_radps"] == info["gyr_radps"]


def test_simulate_is_the_commands(tmp_path):
    path = tmp_path / "tilt.hdf5"
    cli("simulate", "--scenario", "static-tilt", "--roll", 20, "--duration", 5, "--seed", 7, "--out", path)
    ours = imulab.simulate("static-tilt", seed=7, roll_deg=20, duration_s=5)
    theirs = imulab.read(path)
    for key in ("t", "gyr", "acc", "temp_c", "truth_q"):
        np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)
    assert ours["extra"].keys() == theirs["extra"].keys()
    # The CSV recorder writes time to the µs, the samples in shortest round-trip form.
    csv = tmp_path / "tilt.csv"
    cli("simulate", "--scenario", "static-tilt", "--roll", 20, "--duration", 5, "--seed", 7, "--out", csv)
    theirs = imulab.read(csv)
    np.testing.assert_allclose(ours["t"], theirs["t"], rtol=0, atol=0.5e-6)
    np.testing.assert_array_equal(ours["acc"], theirs["acc"])


def test_simulate_takes_the_scenarios_ranges(tmp_path):
    # foot-walk states ±16 g and ±2000 °/s (a foot's 474 °/s would clip at the default ±250 °/s), as
    # `imulab simulate` uses them; a range given is kept.
    foot = imulab.simulate("foot-walk", model="mpu6050-calibrated")
    assert foot["meta"]["gyro_range_dps"] == "2000" and foot["meta"]["accel_range_g"] == "16"
    assert np.degrees(np.abs(foot["gyr"]).max()) > 400
    clipped = imulab.simulate("foot-walk", model="mpu6050-calibrated", gyro_range_dps=250)
    assert clipped["meta"]["gyro_range_dps"] == "250"
    assert np.degrees(np.abs(clipped["gyr"]).max()) == pytest.approx(250, abs=0.2)  # int16 at 131 LSB/(°/s)
    assert imulab.simulate("static-tilt", duration_s=1)["meta"]["gyro_range_dps"] == "250"


@pytest.mark.parametrize("suffix", ["csv", "hdf5"])
def test_write_then_read_gives_the_recording_back(tmp_path, suffix):
    data = imulab.simulate("random-motion", seed=2, duration_s=3)
    path = tmp_path / f"log.{suffix}"
    imulab.write(path, data)
    back = imulab.read(path)
    for key in ("t", "gyr", "acc", "temp_c", "truth_q", "truth_pos"):
        np.testing.assert_array_equal(data[key], back[key], err_msg=key)
    for name, values in data["extra"].items():
        np.testing.assert_array_equal(values, back["extra"][name], err_msg=name)
    assert back["rate_hz"] == data["rate_hz"]


def test_read_a_csv_is_pythons_own_floats_of_its_fields(tmp_path):
    # The arrays the reader writes straight from the text, against Python's float() of each field
    # (correctly rounded, as the reader is): odd widths, exponents, -0, 17 digits, CRLF, a comment and a
    # blank line between rows, magnetometer fields empty on some rows (NaN), the reference and movement.
    header = ("time_s,seq,device_time_us,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,"
              "temp_c,mag_x_uT,mag_y_uT,mag_z_uT,true_qw,true_qx,true_qy,true_qz,movement,note")
    rows = []
    rng = np.random.default_rng(5)
    for i in range(3000):
        v = [f"{i / 1000:.3f}", str(i), str(10**12 + 997 * i)]
        v += [repr(float(x)) for x in rng.normal(0, 3, 3)]
        v += ["-0", f"{rng.normal():.5e}", f"{rng.normal() * 1e-7!r}"]
        v += [f"{20 + i / 3000:.2f}"]
        v += ["", "", ""] if i % 3 else [repr(float(x)) for x in rng.normal(0, 40, 3)]
        v += [repr(float(x)) for x in rng.normal(0, 1, 4)] + [str(i % 2), f"{rng.integers(-99, 99)}E-2"]
        rows.append(",".join(v))
    text = "# sample_rate_hz: 1000\n" + header + "\n" + "\n".join(
        r + ("\r" if i % 5 == 0 else "") + ("\n# a comment\n" if i == 1500 else "") for i, r in enumerate(rows)) + "\n\n"
    path = tmp_path / "varied.csv"
    path.write_bytes(text.encode())
    data = imulab.read(path)
    fields = [r.split(",") for r in rows]

    def floats(cols):
        return np.array([[float(f[c]) if f[c] else np.nan for c in cols] for f in fields])

    np.testing.assert_array_equal(data["t"], floats([0])[:, 0])
    np.testing.assert_array_equal(data["acc"], floats([3, 4, 5]))
    np.testing.assert_array_equal(data["gyr"], floats([6, 7, 8]))
    assert np.signbit(data["gyr"][:, 0]).all()  # -0 stays -0
    np.testing.assert_array_equal(data["temp_c"], floats([9])[:, 0])
    np.testing.assert_array_equal(data["mag"], floats([10, 11, 12]))  # NaN where the row has none
    assert np.isnan(data["mag"][1]).all() and np.isfinite(data["mag"][0]).all()
    np.testing.assert_array_equal(data["truth_q"], floats([13, 14, 15, 16]))
    np.testing.assert_array_equal(data["extra"]["note"], floats([18])[:, 0])
    assert data["seq"].dtype == np.uint32 and (data["seq"] == np.arange(3000)).all()
    assert data["device_time_us"].dtype == np.uint64
    assert (data["device_time_us"] == 10**12 + 997 * np.arange(3000, dtype=np.uint64)).all()
    assert data["movement"].dtype == bool and (data["movement"] == (np.arange(3000) % 2 == 1)).all()
    assert data["rate_hz"] == 1000.0
    # The arrays own their memory: C-contiguous, writable, alive after the dict is gone.
    acc = data["acc"]
    del data
    assert acc.flags["C_CONTIGUOUS"] and acc.flags["WRITEABLE"]
    acc[0, 0] = 1.5
    assert acc[0, 0] == 1.5 and acc[1, 0] == float(fields[1][3])


def test_write_needs_the_sensors():
    with pytest.raises(ValueError, match="no 'acc'"):
        imulab.write("/tmp/never.csv", {"t": np.zeros(2), "gyr": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="'acc' must be N×3"):
        imulab.write("/tmp/never.csv", {"t": np.zeros(2), "gyr": np.zeros((2, 3)), "acc": np.zeros((2, 2))})


def test_an_input_error_says_where(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n"
                    "0,0,0,9.8,0,0,0\n"
                    "0.01,0,zero,9.8,0,0,0\n")
    with pytest.raises(imulab.InputError) as e:
        imulab.read(path)
    assert (e.value.file, e.value.line, e.value.column) == (str(path), 3, 3)
    assert e.value.field == "acc_y_mps2" and e.value.value == "zero"
    assert f"{path}:3:3" in str(e.value)
    assert isinstance(e.value, ValueError)


def test_a_dialect_by_name(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n0,0,0,9.8,0,0,0\n")
    assert imulab.read(path, "imulab")["acc"][0, 2] == 9.8
    with pytest.raises(imulab.InputError, match="xio"):
        imulab.read(path, "no-such-dialect")


def test_dataframe(sim_log):
    pd = pytest.importorskip("pandas")
    frame = imulab.read(sim_log, dataframe=True)
    data = imulab.read(sim_log)
    assert isinstance(frame, pd.DataFrame)
    np.testing.assert_array_equal(frame.index.to_numpy(), data["t"])
    np.testing.assert_array_equal(frame["gyr_y_radps"].to_numpy(), data["gyr"][:, 1])
    assert frame.attrs["rate_hz"] == data["rate_hz"]
