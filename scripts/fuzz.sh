#!/usr/bin/env bash
# Builds the libFuzzer harnesses (tests/fuzz) and runs each for a while: `make fuzz FUZZ_SECONDS=N`.
#   scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]     (all targets when none is named)
# FUZZ_JOBS=K runs K targets at once. Corpora grow in BUILD_DIR/fuzz/corpus/<target> from run to
# run (seeded from the test fixtures each time); a crashing input lands in
# BUILD_DIR/fuzz/crashes/<target>/ and makes the script fail. To keep one fixed, copy it to
# tests/fuzz/regressions/<target>/ — the default test suite replays everything there.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build-fuzz}
SECONDS_EACH=${2:-60}
shift 2 || true
JOBS=${FUZZ_JOBS:-1}

bash scripts/install-deps.sh --fuzz
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 -DSD_FUZZ=ON > /dev/null
cmake --build "$BUILD" -j"$(nproc 2>/dev/null || echo 2)" --target fuzzers

TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  for f in "$BUILD"/bin/fuzz_*; do
    t=$(basename "$f"); t=${t#fuzz_}
    [ "$t" = seeds ] || TARGETS+=("$t")
  done
fi

W="$BUILD/fuzz"
mkdir -p "$W/crashes"
rm -rf "$W/seeds" "$W/logs"
mkdir -p "$W/seeds" "$W/logs"
"$BUILD/bin/fuzz_seeds" "$W/seeds"
touch "$W/logs/.started"  # failures are the artifacts newer than this (older ones are past runs')

run_one() {
  local t=$1
  mkdir -p "$W/corpus/$t" "$W/crashes/$t"
  # -rss_limit_mb also bounds every single allocation: a parser that allocates from an untrusted
  # count before checking it shows up as a "malloc limit" crash.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
    "$BUILD/bin/fuzz_$t" -max_total_time="$SECONDS_EACH" -timeout=20 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$W/crashes/$t/" "$W/corpus/$t" "$W/seeds/$t" > "$W/logs/$t.log" 2>&1
}

status=0
running=0
for t in "${TARGETS[@]}"; do
  if [ ! -x "$BUILD/bin/fuzz_$t" ]; then echo "fuzz: no target $t" >&2; exit 2; fi
  if [ "$running" -ge "$JOBS" ]; then
    wait -n || true  # a slot frees when any run ends (a crash ends one early)
    running=$((running - 1))
  fi
  run_one "$t" &
  running=$((running + 1))
done
wait || true

printf '%-16s %10s %9s %8s %8s %8s\n' target executions exec/s coverage corpus crashes
for t in "${TARGETS[@]}"; do
  log="$W/logs/$t.log"
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || true)
  corpus=$(find "$W/corpus/$t" -type f | wc -l)
  # crash-, leak-, timeout- and oom- files fail a run; slow-unit- files (inputs over 10 s, which a
  # busy machine makes of anything) do not.
  crashes=$(find "$W/crashes/$t" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) \
            -newer "$W/logs/.started" | wc -l)
  printf '%-16s %10s %9s %8s %8s %8s\n' "$t" "${execs:-?}" "${rate:-?}" "${cov:-?}" "$corpus" "$crashes"
  if [ "$crashes" -gt 0 ] || ! grep -q 'Done [0-9]* runs' "$log"; then
    status=1
    echo "fuzz: $t failed; see $log" >&2
    grep -m3 -E 'ERROR|SUMMARY|terminate|what\(\)' "$log" >&2 || true
  fi
done
exit $status
