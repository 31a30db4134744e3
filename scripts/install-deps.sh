#!/usr/bin/env bash
# Installs the Debian 12 packages splatdeform needs; does nothing when they are all present.
# Idempotent: apt-get runs only for missing packages. Needs root (or sudo).
#   --fuzz   also clang 14 and its libFuzzer runtime (`make fuzz`)
set -euo pipefail

PACKAGES=(
  build-essential cmake ccache pkg-config
  libeigen3-dev
  libtbb-dev
  libcli11-dev
  nlohmann-json3-dev
  libopenimageio-dev
  libcgal-dev libgmp-dev libmpfr-dev
  libopenmesh-dev
  libembree-dev
  libceres-dev
  zlib1g-dev
  fonts-dejavu-core
  catch2
)

for arg in "$@"; do
  case "$arg" in
    --fuzz) PACKAGES+=(clang-14 libclang-rt-14-dev) ;;
    *) echo "install-deps: unknown option $arg (see the comment at the top)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
