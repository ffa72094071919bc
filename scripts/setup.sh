#!/usr/bin/env bash
# imulab set-up: installs what is missing (Debian packages), builds, then runs the main job or the tests.
#
#   scripts/setup.sh run [FILE]   install + build (release) + the main job (simulated MPU6050, or FILE)
#   scripts/setup.sh test         install + build (release, and debug with ASan/UBSan) + every test
#   scripts/setup.sh build        install + build (release) only
#
# Works as root or as a user with sudo; a second run installs nothing and rebuilds only what changed.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$(pwd)
# ccache keys on paths relative to the clone, and not on the build folder's path (which only debug
# info records), so that another clone of the same sources (CI's) reuses the objects of this one.
export CCACHE_BASEDIR="$ROOT" CCACHE_NOHASHDIR=1
MODE=${1:-run}
[ $# -gt 0 ] && shift

# Every Debian package the build, the tests and the main job use; the reason for each is in README.md.
PACKAGES=(
  g++ cmake ninja-build pkg-config git
  libeigen3-dev libcli11-dev libfmt-dev nlohmann-json3-dev libcpp-httplib-dev
  libboost-dev libserialport-dev libhdf5-dev
  libzstd-dev liblz4-dev libsqlite3-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib libnewlib-arm-none-eabi qemu-system-arm
  make arduino-mk arduino-core-avr gcc-avr avr-libc
  clang-format clang-tidy
  clang-14 libclang-rt-14-dev
  chromium
  ccache
  dpkg-dev file
  pybind11-dev python3-dev python3-numpy python3-pytest python3-pandas python3-venv python3-pip
)

say() { printf '\033[1m== %s\033[0m\n' "$*" >&2; }

install_packages() {
  local missing=() p
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
    sudo=(sudo)
  fi
  say "installing Debian packages: ${missing[*]}"
  "${sudo[@]}" apt-get update -q
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
}

build() {  # build PRESET
  say "building ($1)"
  cmake --preset "$1" >/dev/null
  cmake --build --preset "$1"
}

# The dashboard page (web/): npm packages from the committed package-lock.json, then Vite's build into
# web/dist, which `imulab serve` serves. Each step only when its inputs changed.
build_page() {
  if ! command -v npm >/dev/null; then  # Debian's nodejs comes without npm; NodeSource's includes it
    PACKAGES=(npm)
    install_packages
  fi
  if [ ! -f web/node_modules/.package-lock.json ] || [ web/package-lock.json -nt web/node_modules/.package-lock.json ]; then
    say "npm ci (web/)"
    (cd web && npm ci --no-audit --no-fund)
  fi
  if [ ! -f web/dist/index.html ] || [ -n "$(find web/src web/index.html web/vite.config.ts web/package-lock.json -newer web/dist/index.html 2>/dev/null | head -1)" ]; then
    say "building the page (web/ → web/dist)"
    (cd web && npm run build --silent)
  fi
}

# `import imulab` in Debian's python3 after the set-up: a .pth file in the user's site-packages names
# this clone's module (build/release/python). Rewritten on every run (written beside it, then renamed
# over it, so that a link in its place is replaced, not followed); nothing else is installed.
link_python_module() {
  [ -f build/release/python/imulab/__init__.py ] || return 0
  local site
  site=$(/usr/bin/python3 -m site --user-site) || return 0
  mkdir -p "$site"
  printf '%s\n' "$ROOT/build/release/python" >"$site/.imulab.pth.$$"
  mv -f "$site/.imulab.pth.$$" "$site/imulab.pth"
  say "import imulab: $site/imulab.pth names $ROOT/build/release/python"
}

main_job() {  # main_job [FILE]
  local bin="$ROOT/build/release/app/imulab" out="$ROOT/build/release/demo"
  mkdir -p "$out"
  if [ $# -gt 0 ]; then
    say "imulab info $1"
    "$bin" info "$1"
    local ext=hdf5
    [ "$(head -c 4 "$1" | od -An -c | tr -d ' ')" = "211HDF" ] && ext=csv
    say "imulab convert $1 → $out/converted.$ext"
    "$bin" convert "$1" "$out/converted.$ext"
    return
  fi
  # The embedded default: the simulated MPU6050 (no hardware, no data needed).
  say "imulab simulate: 60 s of random motion on a simulated MPU6050 (datasheet error model, seed 1)"
  "$bin" simulate --scenario random-motion --model mpu6050 --seed 1 --rate 200 --out "$out/sim.csv"
  say "imulab info $out/sim.csv"
  "$bin" info "$out/sim.csv"
  "$bin" convert "$out/sim.csv" "$out/sim.hdf5"
  local trial="$ROOT/../shared/data/broad/02_undisturbed_slow_rotation_B.hdf5"
  if [ -e "$trial" ]; then
    say "imulab info on a BROAD benchmark trial: $trial"
    "$bin" info "$trial"
  fi
  say "logs in $out; try '$bin --help' or 'scripts/setup.sh run FILE' on your own recording"
  # The live dashboard on the simulated board (Ctrl-C stops it).
  say "imulab serve: open http://127.0.0.1:8080 (Ctrl-C to stop)"
  mkdir -p "$out/recordings"
  cp "$out/sim.csv" "$out/recordings/sim-random-motion.csv"  # to try the replay source on
  exec "$bin" serve --recordings "$out/recordings"
}

install_packages
case "$MODE" in
  build) build release; link_python_module; build_page ;;
  run) build release; link_python_module; build_page; main_job "$@" ;;
  test)
    build release
    link_python_module
    if [ -f build/release/python/imulab/__init__.py ]; then
      say "python3 -c 'import imulab' (the module the set-up named)"
      (cd / && /usr/bin/python3 -c "import imulab; print('imulab', imulab.__version__, imulab.__file__)")
    fi
    build_page
    say "tests (release)"
    ctest --preset release
    say "browser tests (Chromium, headless): the dashboard on the simulated board"
    node web/tests/browser.mjs build/release/app/imulab build/release/web-artifacts
    say "clang-tidy on the project's own sources"
    scripts/check-tidy build/release
    build debug
    # The 24 h soak and the whole-benchmark evaluations of the Kalman filters (22 trials, ~10^6
    # samples through eskf and its smoother) are release-only: under the sanitizers they take longer
    # than CI's budget, and the same estimator code runs under ASan in core_tests. So are the checks
    # that do not run the sanitized code (formatting, the include/link boundaries, the fuzzer's own
    # clang build, the AVR and Cortex-M3 cross builds, the install and the .deb), and the Python module's
    # tests (an interpreter does not load the sanitizers' runtime first; the debug preset builds no module).
    say "tests (debug, AddressSanitizer + UndefinedBehaviorSanitizer; the long soak, the BROAD Kalman evaluations, the build-independent checks and the Python tests run in release only)"
    ctest --preset debug --label-exclude '^(long_tests|lint|fuzz|firmware|cortex_m3|packaging|python)$' \
      --exclude-regex '^EvalBroad\.(DefaultEstimator|WithTheSensorDelay)'
    ;;
  *) echo "usage: scripts/setup.sh run [FILE] | test | build" >&2; exit 2 ;;
esac
