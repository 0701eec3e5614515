#!/usr/bin/env bash
# Sets up fas-control: Debian/Ubuntu system packages (when we may install them), then a venv.
set -euo pipefail
venv=${1:-.venv}
pkgs=(libosmesa6 libegl1 libegl-mesa0 libgl1-mesa-dri jackd2 libasound2 libhidapi-hidraw0 ffmpeg xvfb libsndfile1 libportaudio2)
pkgs+=(chromium)  # the stage's browser tests (headless, tests/browser.py)
missing=()
python3 -c 'import ensurepip, venv' 2>/dev/null || pkgs+=(python3-venv)  # Debian splits venv out of python3
command -v cc >/dev/null 2>&1 || pkgs+=(gcc)  # tests build the PCA9685 sketch's protocol code (devices/firmware/)
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then sudo=""; elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo="sudo"; else sudo="none"; fi
  if [ "$sudo" = none ]; then
    echo "fas-control setup: please install these system packages, then run again: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
  echo "Installing system packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' || {
  echo "fas-control setup: needs Python 3.11 or newer (found $(python3 --version 2>&1))" >&2; exit 1; }
python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
"$venv/bin/python" -m pip install -q -e ".[test]"
"$venv/bin/python" -m pip check
