#!/usr/bin/env bash
# Sculptbench set-up, build and run, on Debian 12.
#
#   ./sculptbench.sh demo [DEMO ARGS...]   install what is missing, build (Release), run the demo
#   ./sculptbench.sh test                  install what is missing, build, run every test (ctest)
#   ./sculptbench.sh build                 install what is missing and build only
#
# Only Debian packages that are not installed yet are installed, and the script names them
# first. Re-running skips the install and rebuilds incrementally. CI=true turns warnings into
# errors. The build folders are build/ (Release) and build-tsan/ (ThreadSanitizer, test only).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"

build_packages=(
  cmake g++ ninja-build pkg-config
  libvulkan-dev mesa-vulkan-drivers glslang-tools
  libglfw3-dev libglm-dev libopenmesh-dev libeigen3-dev
  libhidapi-dev libserialport-dev
  libcli11-dev libspdlog-dev nlohmann-json3-dev libstb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libocct-data-exchange-dev
)
# The tests also need the Khronos validation layer and a virtual X server for the window path.
test_packages=(vulkan-validationlayers xvfb xauth)

log() { printf '[sculptbench] %s\n' "$*" >&2; }

install_missing() {
  local missing=()
  for p in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  if [ ${#missing[@]} -eq 0 ]; then
    log "all ${#} Debian packages already installed"
    return
  fi
  log "installing missing Debian packages: ${missing[*]}"
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { log "not root and no sudo: install ${missing[*]} by hand"; exit 1; }
    sudo=(sudo)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

jobs() { nproc 2>/dev/null || echo 2; }

configure_and_build() {
  local dir=$1; shift
  local werror=OFF
  if [ "${CI:-}" = "true" ]; then werror=ON; fi
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    log "configuring $dir"
    cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSCULPTBENCH_WERROR="$werror" "$@"
  else
    cmake -S . -B "$dir" -DSCULPTBENCH_WERROR="$werror" "$@" >/dev/null
  fi
}

build_main() {
  configure_and_build build
  log "building (Release, $(jobs) jobs)"
  cmake --build build -j "$(jobs)"
}

cmd=${1:-}
shift || true
case "$cmd" in
  demo)
    install_missing "${build_packages[@]}"
    build_main
    log "running: build/bin/sculptbench demo $*"
    if [ $# -eq 0 ]; then set -- --out out/demo; fi
    exec build/bin/sculptbench demo "$@"
    ;;
  test)
    install_missing "${build_packages[@]}" "${test_packages[@]}"
    build_main
    # ThreadSanitizer build of the concurrency tests (tests/CMakeLists.txt says which).
    configure_and_build build-tsan -DSCULPTBENCH_TSAN=ON -DSCULPTBENCH_BENCHMARKS=OFF
    log "building the ThreadSanitizer tests"
    cmake --build build-tsan -j "$(jobs)" --target sb_tests_runtime
    log "running the ThreadSanitizer tests"
    TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
      ctest --test-dir build-tsan --output-on-failure -j "$(jobs)"
    log "running the test suite"
    ctest --test-dir build --output-on-failure -j "$(jobs)" --timeout 600
    ;;
  build)
    install_missing "${build_packages[@]}"
    build_main
    ;;
  *)
    echo "usage: $0 demo [--out DIR] | test | build" >&2
    exit 2
    ;;
esac
