#!/usr/bin/env bash
# Installs every dependency, builds nudge and runs the main job (the README's first command):
# `nudge demo`, the whole pipeline on one simulated heap of built-in objects -- hypotheses,
# pushes, segmentation, the learned model, shape completion, the mesh, the grasp plan, the
# reactive grasp and the lift. Open out/demo/report.html in a browser.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target nudge
./build/bin/nudge demo --seed 1 --out out/demo
