#!/usr/bin/env bash
# One-command, idempotent set-up of pc2d on a fresh machine (Debian/Ubuntu, Python >= 3.10).
# Installs the system library Open3D needs, torch first (the CPU build unless a torch is already there, so a
# user's CUDA build is kept), then pc2d and the rest of its dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! ldconfig -p 2>/dev/null | grep -q libusb-1.0.so.0; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq && $SUDO apt-get install -y -qq libusb-1.0-0
  else
    echo "setup: please install libusb-1.0 (needed by Open3D) with your system's package manager" >&2
  fi
fi
if ! $PY -c "import torch" >/dev/null 2>&1; then
  $PY -m pip install -q "torch==${PC2D_TORCH_VERSION:-2.13.0}"
fi
$PY -m pip install -q -e ".[dev]"
if command -v pyenv >/dev/null 2>&1; then pyenv rehash; fi  # make the new `pc2d` console script visible
$PY -c "import pc2d, torch, open3d, spconv, transformers; print('pc2d', pc2d.__version__, '| torch', torch.__version__)"
