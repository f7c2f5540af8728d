#!/usr/bin/env bash
# System packages: the libraries MuJoCo needs to render offscreen on a CPU (EGL through Mesa),
# headless Chromium with its chromedriver, which the results-page tests open the page in, and
# the C/C++ compilers, make and Python headers scripts/build_tf2_msgs.sh builds tf2_msgs with
# (PYTHON names the interpreter whose headers are checked, default python3).
# Installs them with apt-get when missing and we are root; otherwise says what to install.
set -euo pipefail
missing=()
ldconfig -p | grep -q 'libEGL.so.1 ' || missing+=(libegl1)
ldconfig -p | grep -q 'libGLESv2.so.2 ' || missing+=(libgles2)
[ -e /usr/share/glvnd/egl_vendor.d/50_mesa.json ] || missing+=(libegl-mesa0 libgl1-mesa-dri)
[ -x /usr/bin/chromium ] || missing+=(chromium)
[ -x /usr/bin/chromedriver ] || missing+=(chromium-driver)
command -v cc >/dev/null || missing+=(gcc)
command -v c++ >/dev/null || missing+=(g++)
command -v make >/dev/null || missing+=(make)
include=$("${PYTHON:-python3}" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
[ -e "$include/Python.h" ] || missing+=(python3-dev)
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
else
  echo "missing system packages: ${missing[*]} (apt-get install them as root)" >&2
  exit 1
fi
