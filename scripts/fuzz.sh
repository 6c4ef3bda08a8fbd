#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, ASan + UBSan) in build-fuzz/ and runs each for a
# bounded time on a copy of its seed corpus, then runs every saved reproducer of
# fuzz/regressions/<target>/ once. Prints one line per target; exits 1 on any finding (crash,
# sanitizer report, an exception other than nudge::Error, an error message that is not one line
# naming the file, more than 2 s or 1 GB for one input). Idempotent; see fuzz/README.md.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 20)
#
# Environment: NUDGE_FUZZ_TARGETS="png mesh" to run some targets only; NUDGE_FUZZ_JOBS=N build
# jobs (default: all cores).
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-20}
if ! [[ $seconds =~ ^[0-9]+$ ]] || ((seconds < 1)); then
  echo "usage: scripts/fuzz.sh [SECONDS_PER_TARGET >= 1]" >&2
  exit 2
fi
all_targets=(frame png point_cloud_ply mesh object_asset object_model push_json)
read -r -a targets <<<"${NUDGE_FUZZ_TARGETS:-${all_targets[*]}}"
build=build-fuzz
jobs=${NUDGE_FUZZ_JOBS:-$(nproc)}
start=$SECONDS

# The dictionaries of each target (fuzz/dict/).
declare -A dicts=(
  [frame]="json png" [png]="png" [point_cloud_ply]="ply" [mesh]="mesh"
  [object_asset]="json mesh png" [object_model]="json ply" [push_json]="json"
)

work=$(mktemp -d "${TMPDIR:-/tmp}/nudge-fuzz-run.XXXXXX")
trap 'rm -rf "$work"' EXIT
# clang with libFuzzer (Debian 12: clang and libclang-rt-14-dev, which clang only recommends).
if ! command -v clang >/dev/null || ! command -v clang++ >/dev/null ||
  ! echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long) { return 0; }' |
  clang++ -fsanitize=fuzzer -x c++ - -o "$work/probe" 2>/dev/null; then
  echo "fuzz: needs clang with libFuzzer (Debian 12: apt-get install clang libclang-rt-14-dev)" >&2
  exit 1
fi

# Configure once (Ninja when there is no cache yet), then build only the fuzz targets.
mkdir -p "$build"
generator=()
if [[ ! -f $build/CMakeCache.txt ]] && command -v ninja >/dev/null; then generator=(-G Ninja); fi
if ! CC=clang CXX=clang++ cmake -S . -B "$build" "${generator[@]}" -DNUDGE_FUZZ=ON \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DNUDGE_BUILD_TESTS=OFF -DNUDGE_BUILD_BENCHMARKS=OFF \
  >"$build/fuzz-configure.log" 2>&1; then
  cat "$build/fuzz-configure.log" >&2
  echo "fuzz: configure failed" >&2
  exit 1
fi
exes=()
for t in "${targets[@]}"; do exes+=("fuzz_$t"); done
if ! cmake --build "$build" -j"$jobs" --target "${exes[@]}" >"$build/fuzz-build.log" 2>&1; then
  tail -n 40 "$build/fuzz-build.log" >&2
  echo "fuzz: build failed (full log: $build/fuzz-build.log)" >&2
  exit 1
fi
echo "fuzz: configured and built ${#targets[@]} targets in $((SECONDS - start)) s"

findings="$build/fuzz-findings"
mkdir -p "$findings"
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

failed=0
for t in "${targets[@]}"; do
  exe="$build/bin/fuzz_$t"
  log="$findings/$t.log"
  corpus="$work/corpus-$t"
  mkdir -p "$corpus"
  cp fuzz/corpus/"$t"/* "$corpus"/
  dict="$work/$t.dict"
  : >"$dict"
  for d in ${dicts[$t]:-}; do cat "fuzz/dict/$d.dict" >>"$dict"; done
  rm -f "$findings/$t"-crash-* "$findings/$t"-timeout-* "$findings/$t"-oom-* \
    "$findings/$t"-leak-* "$findings/$t"-slow-unit-*

  # 1. The saved reproducers of earlier findings, each run once (one process each, since a
  # reproducer that still fails ends its process).
  regress_total=0
  regress_failed=()
  : >"$log.regressions"
  for r in fuzz/regressions/"$t"/*; do
    [[ -f $r ]] || continue
    regress_total=$((regress_total + 1))
    if ! "$exe" -timeout=2 -rss_limit_mb=1024 "$r" >>"$log.regressions" 2>&1; then
      regress_failed+=("$r")
    fi
  done
  regress_status="$((regress_total - ${#regress_failed[@]}))/$regress_total ok"

  # 2. Fuzzing for the time budget.
  status=ok
  if ! "$exe" -max_total_time="$seconds" -timeout=2 -rss_limit_mb=1024 -print_final_stats=1 \
    -dict="$dict" -artifact_prefix="$findings/$t-" "$corpus" >"$log" 2>&1; then
    status=FAILED
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -n 1 | cut -d' ' -f2)
  corp=$(grep -o 'corp: [0-9]*' "$log" | tail -n 1 | cut -d' ' -f2)
  printf 'fuzz_%-16s %-6s %8s runs %6s exec/s  cov %5s  ft %5s  corpus %s -> %s  regressions %s\n' \
    "$t" "$status" "${runs:-?}" "${speed:-?}" "${cov:-?}" "${ft:-?}" \
    "$(find fuzz/corpus/"$t" -type f | wc -l)" "${corp:-?}" "$regress_status"
  if [[ $status != ok ]]; then
    failed=1
    grep -aE 'nudge-fuzz finding|ERROR: (AddressSanitizer|libFuzzer|LeakSanitizer)|runtime error|SUMMARY|Test unit written' \
      "$log" | head -n 8 | sed 's/^/    /'
    echo "    full log: $log" >&2
  fi
  if ((${#regress_failed[@]})); then
    failed=1
    for r in "${regress_failed[@]}"; do echo "    still fails: $r"; done
    grep -aE 'nudge-fuzz finding|ERROR: (AddressSanitizer|libFuzzer|LeakSanitizer)|runtime error' \
      "$log.regressions" | cut -c1-200 | sed 's/^/      /'
    echo "    full log: $log.regressions" >&2
  fi
done
echo "fuzz: $((SECONDS - start)) s in all"
if ((failed)); then
  echo "fuzz: FAILED; reproducers in $findings (replay one: $build/bin/fuzz_<target> FILE)" >&2
  exit 1
fi
