#!/usr/bin/env bash
# Installs what vcmap needs on a fresh Debian 12 machine. Idempotent: packages that are
# already present are skipped, and apt is not touched at all when nothing is missing.
set -euo pipefail
pkgs=(
  build-essential cmake pkg-config git ccache
  libeigen3-dev libtbb-dev libhdf5-dev hdf5-tools libyaml-cpp-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libomp-dev nlohmann-json3-dev
  python3-numpy python3-h5py python3-matplotlib python3-xarray python3-netcdf4
  python3-h5netcdf netcdf-bin
  python3-dev pybind11-dev python3-pybind11 python3-pytest python3-yaml
  libopenmpi-dev openmpi-bin libhdf5-openmpi-dev
  clang-14 libclang-rt-14-dev
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
echo "setup: all dependencies present"
