#!/usr/bin/env python3
"""The worked example of docs/python.md: a BROAD trial, three estimators, their inclination error.

    PYTHONPATH=build/release/python python3 docs/python_example.py [TRIAL.hdf5] [--out FIGURE.png]
"""
import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")  # a file, no window
import matplotlib.pyplot as plt
import numpy as np

import imulab

ROOT = pathlib.Path(__file__).resolve().parents[1]
TRIAL = ROOT.parent / "shared" / "data" / "broad" / "07_undisturbed_fast_rotation_B.hdf5"

parser = argparse.ArgumentParser()
parser.add_argument("trial", nargs="?", default=TRIAL)
parser.add_argument("--out", default=ROOT / "docs" / "images" / "python-inclination.png")
args = parser.parse_args()

data = imulab.read(args.trial)  # t (s), gyr (rad/s), acc (m/s²), truth_q, movement, rate_hz, meta
print(f"{args.trial}: {len(data['t'])} samples at {data['rate_hz']:.1f} Hz")

fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
for name, params in (("mahony", {"kp": 1.0}), ("madgwick", {"beta": 0.05}), ("eskf", {})):  # the best last, on top
    est = imulab.Estimator(name, data["rate_hz"], **params)
    q = est.run(data["gyr"], data["acc"], t=data["t"])  # N×4 [w x y z], sensor to earth (ENU)
    incl_deg = np.degrees(imulab.error_angles(q, data["truth_q"])["inclination_rad"])
    rmse = imulab.broad_errors(q, data["truth_q"], data["movement"])["inclination_deg"]
    print(f"  {name:9} inclination RMSE {rmse:.2f}° (the benchmark's, over the movement phase)")
    ax.plot(data["t"], incl_deg, lw=0.8, label=f"{name} (RMSE {rmse:.2f}°)")

moving = data["movement"]
ax.fill_between(data["t"], 0, 1, where=moving, transform=ax.get_xaxis_transform(), color="0.92", lw=0,
                label="movement phase (scored)")
ax.set(xlabel="time (s)", ylabel="inclination error (°)", title=pathlib.Path(args.trial).stem, ylim=(0, None))
ax.legend(loc="upper left")
fig.savefig(args.out, dpi=110)
print(f"wrote {args.out}")
