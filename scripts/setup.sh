#!/usr/bin/env bash
# Installs the Debian packages percola needs, by name, if any is missing; with arguments,
# those packages instead (e.g. `scripts/setup.sh liggghts openmpi-bin` for the benchmark).
# As root it runs apt-get; otherwise it prints the exact command and fails.
set -euo pipefail
packages=(g++ make cmake libeigen3-dev libhdf5-dev libcgal-dev libceres-dev libcli11-dev
          libgtest-dev python3 python3-numpy python3-matplotlib python3-h5py python3-meshio)
[ $# -gt 0 ] && packages=("$@")
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "percola setup: missing Debian packages: ${missing[*]}" >&2
  echo "run as root:  apt-get update && $cmd" >&2
  exit 1
fi
echo "percola setup: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
