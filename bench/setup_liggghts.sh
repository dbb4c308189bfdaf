#!/usr/bin/env bash
# Installs what `make -f Makefile.study bench` needs besides percola: Debian's LIGGGHTS 3.8,
# Open MPI's mpirun and GNU time (peak resident memory), if any is missing.
set -euo pipefail
exec bash "$(dirname "$0")/../scripts/setup.sh" liggghts openmpi-bin time
