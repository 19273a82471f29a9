#!/usr/bin/env bash
# Make the virtualenv and install interseg with its test extras plus the optional extras in
# $INTERSEG_EXTRAS (default "ray,ros2": the Ray executor and ROS 2 over Zenoh, so `make test` runs
# every test; INTERSEG_EXTRAS= installs neither), and the Debian libraries the native wheels
# need: libusb-1.0-0 (open3d), libgomp1 (LightGBM's OpenMP) and Mesa EGL/OSMesa (headless MuJoCo
# rendering).
set -euo pipefail
VENV=${1:-.venv}
need=()
for pkg in libusb-1.0-0 libgomp1 libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  echo "setup: installing Debian packages: ${need[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi
PYTHON=${PYTHON:-python3}
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
optional=${INTERSEG_EXTRAS-ray,ros2}
extras="test${optional:+,$optional}"
"$VENV/bin/python" -m pip install -q -e ".[$extras]"
echo "setup: ready ($VENV)"
