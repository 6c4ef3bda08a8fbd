#!/usr/bin/env bash
# Builds nudge and runs the whole test suite (the README's second command): the unit, world and
# CLI tests (ctest), then every fuzz target for 20 s and the saved fuzz reproducers
# (scripts/fuzz.sh, clang + libFuzzer, ~3.5 min).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 900
bash scripts/fuzz.sh 20
