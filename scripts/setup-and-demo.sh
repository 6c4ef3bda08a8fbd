#!/usr/bin/env bash
# Installs every dependency, builds nudge and runs the main job (the README's first command).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target nudge
./build/bin/nudge scene --seed 1 --out out/scene-1
