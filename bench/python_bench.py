#!/usr/bin/env python3
"""The Python module's two speed figures (docs/python.md):

1. Estimator("eskf").run over the 22 BROAD trials against the C++ batch path on the same samples
   (bench/estimators_bench BM_AnyEstimatorRun/eskf: AnyEstimator::run, its ns per sample); target
   Python ≤ 1.2 × C++, i.e. the binding adds no per-sample cost.
2. imulab.read of a 10^6-row imulab CSV against pandas.read_csv of the same file; target ≥ 5×.

    PYTHONPATH=build/release/python python3 bench/python_bench.py [--build-dir build/release] [--rows N]

Best of 3 runs each (the machine is shared): the estimator's ratio in CPU time (its wall-clock one
beside it), the read's in wall-clock time (imulab reads on every core, pandas on one); files are read
once untimed first, so all start warm.
"""
import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time


ROOT = pathlib.Path(__file__).resolve().parents[1]


def best_of(runs, f):
    """The least wall-clock and the least CPU time (s) of `runs` calls: on a shared machine the CPU
    time is the steadier figure, the wall-clock time what a user waits."""
    wall, cpu = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def estimator_figure(imulab, build, broad):
    files = sorted(p for p in broad.glob("*.hdf5")) if broad.is_dir() else []
    if not files:
        print(f"estimator: the BROAD data set is absent ({broad}): no figure (IMULAB_SHARED_DIR names the folder "
              "holding data/broad)")
        return None
    trials = [imulab.read(f) for f in files]
    samples = sum(len(t["t"]) for t in trials)

    def run_all():
        for t in trials:
            imulab.Estimator("eskf", t["rate_hz"]).run(t["gyr"], t["acc"], t=t["t"])

    py_wall, py_cpu = (x / samples * 1e9 for x in best_of(3, run_all))
    print(f"estimator: Estimator('eskf').run over {len(files)} BROAD trials ({samples} samples), ns/sample: "
          f"{py_wall:.1f} wall-clock, {py_cpu:.1f} CPU")
    bench = build / "bench" / "estimators_bench"
    if not bench.exists():
        print(f"estimator: no {bench} (cmake --build {build} --target estimators_bench): no C++ figure to compare")
        return None
    out = subprocess.run([str(bench), "--benchmark_filter=BM_AnyEstimatorRun/eskf$", "--benchmark_format=json",
                          "--benchmark_repetitions=3"], capture_output=True, text=True, check=True,
                         env={**os.environ, "IMULAB_SHARED_DIR": str(broad.parents[1])})
    runs = [b for b in json.loads(out.stdout)["benchmarks"] if b.get("run_type") == "iteration"]
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[runs[0]["time_unit"]] / samples  # per iteration → per sample
    cpp_wall = min(b["real_time"] for b in runs) * scale
    cpp_cpu = min(b["cpu_time"] for b in runs) * scale
    print(f"estimator: C++ AnyEstimator::run (estimators_bench BM_AnyEstimatorRun/eskf, the same samples), "
          f"ns/sample: {cpp_wall:.1f} wall-clock, {cpp_cpu:.1f} CPU")
    ratio = py_cpu / cpp_cpu
    print(f"estimator: Python / C++ = {ratio:.3f} CPU, {py_wall / cpp_wall:.3f} wall-clock (target ≤ 1.2): "
          f"{'ok' if ratio <= 1.2 else 'MISSED'}")
    return ratio


def read_figure(imulab, build, rows):
    try:
        import pandas as pd
    except ImportError:
        print("read: pandas is not installed (Debian: python3-pandas): no figure")
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "log.csv"
        rate = 1000.0
        data = imulab.simulate("random-motion", seed=1, rate_hz=rate, duration_s=rows / rate)
        data = {k: data[k][:rows] for k in ("t", "gyr", "acc", "temp_c", "seq", "device_time_us")} | {"meta": data["meta"]}
        imulab.write(path, data)
        n = len(data["t"])
        imulab.read(path), pd.read_csv(path, comment="#")  # warm the page cache
        ours = best_of(3, lambda: imulab.read(path))[0]
        theirs = best_of(3, lambda: pd.read_csv(path, comment="#"))[0]
        size = path.stat().st_size / 1e6
        reader = build / "bench" / "csv_read_bench"  # the C++ reader alone, for what the binding adds
        cpp = None
        if reader.exists():
            out = subprocess.run([str(reader), "--read", str(path), "--repeat", "3"], capture_output=True, text=True,
                                 check=True).stdout
            cpp = float(re.search(r"median ([0-9.]+) s", out).group(1))
    ratio = theirs / ours
    print(f"read: {n} rows, {size:.0f} MB: imulab.read {ours * 1e3:.0f} ms, pandas.read_csv {theirs * 1e3:.0f} ms"
          + (f" (the C++ read_csv alone, median: {cpp * 1e3:.0f} ms)" if cpp else ""))
    print(f"read: pandas / imulab = {ratio:.1f} (target ≥ 5): {'ok' if ratio >= 5 else 'MISSED'}")
    return ratio


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--build-dir", default=str(ROOT / "build" / "release"))
    parser.add_argument("--rows", type=int, default=1_000_000)
    args = parser.parse_args()
    build = pathlib.Path(args.build_dir)
    sys.path.insert(0, str(build / "python"))
    import imulab

    shared = pathlib.Path(os.environ.get("IMULAB_SHARED_DIR", ROOT.parent / "shared"))
    print(f"imulab {imulab.__version__} from {pathlib.Path(imulab.__file__).parent}")
    estimator_figure(imulab, build, shared / "data" / "broad")
    read_figure(imulab, build, args.rows)


if __name__ == "__main__":
    main()
