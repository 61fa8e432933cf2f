#!/usr/bin/env bash
# Installs every build and test dependency of amrg from Debian 12 packages.
set -euo pipefail
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends \
  build-essential cmake pkg-config git ca-certificates \
  libopenmesh-dev libeigen3-dev libcli11-dev zlib1g-dev \
  libopenimageio-dev openimageio-tools libtbb-dev nlohmann-json3-dev \
  libtinygltf-dev libdraco-dev draco \
  libgtest-dev libgmock-dev libbenchmark-dev python3
