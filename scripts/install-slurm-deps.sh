#!/usr/bin/env bash
# Installs what scripts/encode-parallel.sh and tests/slurm/check.sh need from
# Debian 12 packages: Slurm (slurmctld, slurmd and the client commands), MUNGE
# (Slurm's authentication) and GNU parallel. Exits non-zero when they cannot be
# installed (no network, no root), so that .ci/run skips the Slurm check.
set -euo pipefail

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends slurm-wlm munge parallel
