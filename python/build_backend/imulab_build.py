"""PEP 517 build backend of the `imulab` Python module: configures and builds the CMake target
imulab_python, then writes the wheel with zipfile. Standard library only, so `pip install .` needs no
download (no setuptools in an isolated build environment).

The build folder is build/pip in the clone (kept: a second install rebuilds only what changed), or
$IMULAB_BUILD_DIR, or config setting build-dir (`pip install . -C build-dir=build/release` reuses the
release preset's build, whose interpreter must then be the one pip runs).
"""

import base64
import hashlib
import os
import pathlib
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[2]
NAME = "imulab"


def _version():
    text = (ROOT / "CMakeLists.txt").read_text()
    return re.search(r"project\(imulab VERSION ([0-9.]+)", text).group(1)


def _tag():
    impl = f"cp{sys.version_info.major}{sys.version_info.minor}"
    platform = sysconfig.get_platform().replace("-", "_").replace(".", "_")
    return f"{impl}-{impl}-{platform}"


def _build_dir(config_settings):
    chosen = (config_settings or {}).get("build-dir") or os.environ.get("IMULAB_BUILD_DIR") or "build/pip"
    path = pathlib.Path(chosen)
    return path if path.is_absolute() else ROOT / path


def _build(config_settings):
    build = _build_dir(config_settings)
    cmake = shutil.which("cmake")
    if cmake is None:
        raise RuntimeError("imulab: cmake is needed to build the module (Debian: apt install cmake)")
    if not (build / "CMakeCache.txt").exists():
        configure = [cmake, "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                     "-DIMULAB_BUILD_TESTS=OFF", "-DIMULAB_BUILD_BENCH=OFF", "-DIMULAB_PYTHON=ON",
                     f"-DPython_EXECUTABLE={sys.executable}"]
        if shutil.which("ninja"):
            configure += ["-G", "Ninja"]
        subprocess.run(configure, check=True, stdout=sys.stderr)
    subprocess.run([cmake, "--build", str(build), "--target", "imulab_python"], check=True, stdout=sys.stderr)
    package = build / "python" / NAME
    if not any(package.glob("_imulab*.so")):
        raise RuntimeError(f"imulab: the build in {build} made no extension module in {package}")
    return package


def _record_line(name, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def _metadata():
    return (f"Metadata-Version: 2.1\nName: {NAME}\nVersion: {_version()}\n"
            "Summary: Test bench for low-cost MEMS IMUs: estimators, logs, simulator, calibration, the BROAD benchmark\n"
            "Requires-Python: >=3.9\nRequires-Dist: numpy\n")


def get_requires_for_build_wheel(config_settings=None):
    return []


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    info = pathlib.Path(metadata_directory) / f"{NAME}-{_version()}.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(_metadata())
    return info.name


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    package = _build(config_settings)
    version = _version()
    wheel_name = f"{NAME}-{version}-{_tag()}.whl"
    info = f"{NAME}-{version}.dist-info"
    files = {}
    for f in sorted(package.iterdir()):
        if f.is_file() and f.suffix != ".pyc":
            files[f"{NAME}/{f.name}"] = f.read_bytes()
    files[f"{info}/METADATA"] = _metadata().encode()
    files[f"{info}/WHEEL"] = (f"Wheel-Version: 1.0\nGenerator: imulab_build\nRoot-Is-Purelib: false\n"
                              f"Tag: {_tag()}\n").encode()
    files[f"{info}/top_level.txt"] = f"{NAME}\n".encode()
    record = [_record_line(name, data) for name, data in files.items()] + [f"{info}/RECORD,,"]
    files[f"{info}/RECORD"] = ("\n".join(record) + "\n").encode()
    path = pathlib.Path(wheel_directory) / wheel_name
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            entry = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            entry.external_attr = 0o644 << 16
            z.writestr(entry, data, compress_type=zipfile.ZIP_DEFLATED)
    return wheel_name
