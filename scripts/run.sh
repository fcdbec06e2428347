#!/usr/bin/env bash
# Runs the main job on the shipped example: draws examples/scene.obj seen by
# examples/camera.json into out/scene.svg. On a fresh machine it first installs libtorch
# and builds; later runs take a second. Extra arguments go to the `contours` command.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$hp_root"
cargo build --release --quiet
mkdir -p out
./target/release/human-perspective contours \
    --mesh examples/scene.obj --camera examples/camera.json --out out/scene.svg "$@"
echo "open out/scene.svg to see the drawing" >&2
