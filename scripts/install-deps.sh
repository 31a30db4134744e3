#!/usr/bin/env bash
# Installs the Debian 12 packages splatdeform needs; does nothing when they are all present.
# Idempotent: apt-get runs only for missing packages. Needs root (or sudo).
#   --fuzz             also clang 14 and its libFuzzer runtime (`make fuzz`)
#   --with-node-tools  also Node.js (Debian's, if no node is on PATH) and the npm packages pinned in
#                      scripts/node-tools/package.json, installed into .node-tools/ (ignored): the
#                      peer tool the interoperability tests compare against (splat-transform), the
#                      --html page's 3D viewer (bundled into .node-tools/viewer.bundle.js) and
#                      playwright-core for its browser test
#   --with-blender     also Debian's blender (3.4), for the Blender round-trip test (test_blender)
#   --with-chromium    also Debian's chromium, for the --html page's browser test (test_tools [html])
#   --with-clang-format  also clang-format 14, which the committed .clang-format is checked with
#                      (`make format`, `make format-check`, .ci/run)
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
  zlib1g-dev libzstd-dev libwebp-dev libzip-dev
  fonts-dejavu-core
  catch2
)

NODE_TOOLS=0
for arg in "$@"; do
  case "$arg" in
    --fuzz) PACKAGES+=(clang-14 libclang-rt-14-dev) ;;
    --with-node-tools) NODE_TOOLS=1 ;;
    --with-blender) PACKAGES+=(blender) ;;
    --with-chromium) PACKAGES+=(chromium) ;;
    --with-clang-format) PACKAGES+=(clang-format-14) ;;
    *) echo "install-deps: unknown option $arg (see the comment at the top)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "$NODE_TOOLS" = 1 ] && ! command -v node > /dev/null; then missing+=(nodejs npm); fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ "$NODE_TOOLS" = 1 ]; then
  root="$(cd "$(dirname "$0")/.." && pwd)"
  dest="$root/.node-tools"
  if ! cmp -s "$root/scripts/node-tools/package-lock.json" "$dest/package-lock.json" 2>/dev/null ||
     [ ! -x "$dest/node_modules/.bin/splat-transform" ]; then
    echo "install-deps: installing the npm packages into $dest"
    mkdir -p "$dest"
    cp "$root/scripts/node-tools/package.json" "$root/scripts/node-tools/package-lock.json" "$dest/"
    (cd "$dest" && npm ci --no-audit --no-fund --loglevel=error)
  fi
  # The --html page's script: tools/html/viewer.js with the viewer and three.js, one file.
  if [ ! -f "$dest/viewer.bundle.js" ] || [ "$root/tools/html/viewer.js" -nt "$dest/viewer.bundle.js" ] ||
     [ "$dest/package-lock.json" -nt "$dest/viewer.bundle.js" ]; then
    (cd "$dest" && NODE_PATH="$dest/node_modules" ./node_modules/.bin/esbuild "$root/tools/html/viewer.js" --bundle \
       --format=iife --minify --legal-comments=none --log-level=warning --outfile="$dest/viewer.bundle.js.tmp" &&
     mv "$dest/viewer.bundle.js.tmp" "$dest/viewer.bundle.js")
  fi
fi
