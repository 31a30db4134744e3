#!/usr/bin/env bash
# Regenerates the format fixtures with the real PlayCanvas splat-transform (npm), the tool users
# convert scenes with. Run from this folder:  bash make_fixtures.sh [path/to/splat-transform]
# (default: the copy scripts/install-deps.sh --with-node-tools installs). The files are committed;
# tests only read them.
set -euo pipefail
cd "$(dirname "$0")"
ST=${1:-../../../.node-tools/node_modules/.bin/splat-transform}
"$ST" --version
node make_source.mjs
rm -rf source.compressed.ply source.v3.spz source.v4.spz source.sog unbundled
"$ST" -q source.ply source.compressed.ply
"$ST" -q source.ply --spz-version 3 source.v3.spz
"$ST" -q source.ply --spz-version 4 source.v4.spz
"$ST" -q -g cpu source.ply source.sog
mkdir -p unbundled
"$ST" -q -g cpu source.ply unbundled/meta.json
# The same scene without its SH bands above 0, for the degree-0 paths of each reader.
"$ST" -q source.ply -H 0 source.sh0.compressed.ply
"$ST" -q source.ply -H 0 --spz-version 3 source.sh0.v3.spz
