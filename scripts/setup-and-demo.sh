#!/usr/bin/env bash
# Installs every dependency, builds nudge and runs the main job (the README's first command).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target nudge
# Until `nudge demo` runs the whole pipeline (issue 9): one segmentation episode by pushing in a
# simulated heap of built-in objects (see out/segment-1/push-*/overlay.png and evaluation.json),
# then the segmented object's shape completed by symmetry and meshed (out/shape-1/views.png,
# steps.png, mesh.obj).
./build/bin/nudge segment --seed 1 --out out/segment-1
./build/bin/nudge complete --segmentation out/segment-1 --out out/shape-1
