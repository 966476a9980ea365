#!/usr/bin/env bash
# Builds the ROS interface packages of interfaces/ (tf2_msgs: PyPI has no wheel of it) into the venv with the rosidl
# generator wheels of requirements.txt, as colcon builds any interface package: C, C++, Fast DDS and Python type
# support land in $VENV/lib, $VENV/share and site-packages, where the other message wheels are.
# Idempotent: skipped while the sources, the pins and the import check are unchanged. Called by setup_venv.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=$(cd "${VENV:-.venv}" && pwd)
PY=$VENV/bin/python
for tool in cmake make cc c++; do
  command -v "$tool" >/dev/null || { echo "build_interfaces: '$tool' not found (needed to build tf2_msgs)" >&2; exit 1; }
done

for package in interfaces/*/; do
  name=$(basename "$package")
  stamp=$VENV/share/$name/.built-from
  want=$({ grep "^ros-" requirements.txt; cat "$package"CMakeLists.txt "$package"package.xml "$package"msg/*.msg; } | sha256sum | cut -d' ' -f1)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && "$PY" -c "import $name.msg" 2>/dev/null; then
    continue
  fi
  echo "building ROS interfaces $name into $VENV (once, ~1 min)"
  # The wheels' exported CMake targets name their builder's Python and numpy include directories; CMake refuses
  # targets whose include directories do not exist, so point them at this interpreter's.
  py_include=$("$PY" -c "import sysconfig; print(sysconfig.get_paths()['include'])")
  np_include=$("$PY" -c "import numpy; print(numpy.get_include())")
  { grep -rlE "/opt/python/cp3[0-9]+-cp3[0-9]+/" "$VENV/share" --include='*.cmake' || true; } \
    | xargs -r sed -i -E \
      -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#$py_include#g" \
      -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#$np_include#g"
  build=$VENV/build/$name
  rm -rf "$build"
  log=$VENV/build/$name.log
  mkdir -p "$build"
  if ! (
    export PATH="$VENV/bin:$PATH" CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV"
    cmake -S "$package" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" -DCMAKE_BUILD_TYPE=Release \
      -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$PY" -DPYTHON_EXECUTABLE="$PY" \
      && cmake --build "$build" -j "$(nproc)" && cmake --install "$build"
  ) >"$log" 2>&1; then
    tail -30 "$log" >&2
    echo "build_interfaces: building $name failed (log: $log)" >&2
    exit 1
  fi
  "$PY" -c "import $name.msg" || { echo "build_interfaces: $name built but does not import (log: $log)" >&2; exit 1; }
  echo "$want" > "$stamp"
done
