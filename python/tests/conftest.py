"""Shared set-up of the Python tests: the `imulab` command of the same build (IMULAB_BIN, set by ctest)
and a temporary folder per test."""
import json
import os
import pathlib
import subprocess

import pytest

# Beside the clone, as for the C++ tests; IMULAB_BROAD names another folder.
BROAD = pathlib.Path(os.environ.get("IMULAB_BROAD", pathlib.Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "broad"))


def imulab_bin():
    path = os.environ.get("IMULAB_BIN")
    if not path:
        pytest.skip("IMULAB_BIN (the imulab command of this build) is not set; ctest sets it")
    return path


def cli(*args):
    """Runs the imulab command; returns its stdout, fails the test with its stderr."""
    r = subprocess.run([imulab_bin(), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"imulab {' '.join(map(str, args))} failed:\n{r.stderr}"
    return r.stdout


def cli_json(*args):
    return json.loads(cli(*args))


def broad_trial(name="02_undisturbed_slow_rotation_B.hdf5"):
    path = BROAD / name
    if not path.exists():
        pytest.skip(f"the BROAD data set is not at {BROAD} (IMULAB_BROAD names another folder)")
    return path


@pytest.fixture(scope="session")
def sim_log(tmp_path_factory):
    """A simulated MPU6050 log written by `imulab simulate` (random motion, 20 s at 200 Hz, seed 3):
    its metadata states the ranges, so `imulab filter` narrows the input limits from them."""
    path = tmp_path_factory.mktemp("sim") / "random.csv"
    cli("simulate", "--scenario", "random-motion", "--duration", 20, "--rate", 200, "--seed", 3, "--out", path)
    return path
