#!/usr/bin/env bash
# A fuzzing campaign outside CI (docs/reliability.md, "Fuzzing"): every harness of an asan build,
# one after the other, for RUNS executions each (default 10^7) or, with -t SECONDS, that long each,
# over its seed corpus and the build tree's own corpus, which keeps what it finds.
#   tests/fuzz/campaign.sh [-b BUILD_DIR] [-r RUNS | -t SECONDS] [-j JOBS] [HARNESS...]
# Crashes, leaks, timeouts and out-of-memory inputs go to BUILD_DIR/fuzz/<harness>/artifacts/;
# libFuzzer's log to BUILD_DIR/fuzz/<harness>/campaign.log, whose last lines (executions, cov, ft)
# are printed. Exits non-zero when any harness found something.
set -euo pipefail
src="$(cd "$(dirname "$0")" && pwd)"
build="$src/../../build-asan"
limit=(-runs=10000000)
jobs=1
while getopts "b:r:t:j:" o; do
  case "$o" in
    b) build="$OPTARG" ;;
    r) limit=(-runs="$OPTARG") ;;
    t) limit=(-max_total_time="$OPTARG") ;;
    j) jobs="$OPTARG" ;;
    *) echo "usage: $0 [-b BUILD_DIR] [-r RUNS | -t SECONDS] [-j JOBS] [HARNESS...]" >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
harnesses=("$@")
if [ ${#harnesses[@]} -eq 0 ]; then  # every harness of tests/fuzz
  for f in "$src"/fuzz_*.cpp; do harnesses+=("$(basename "$f" .cpp)"); done
fi

failed=0
for h in "${harnesses[@]}"; do
  exe="$build/tests/fuzz/$h"
  work="$build/fuzz/$h"
  [ -x "$exe" ] || { echo "$h: $exe not built (cmake --build --preset asan --target $h)" >&2; exit 2; }
  mkdir -p "$work/corpus" "$work/artifacts"
  echo "== $h ${limit[*]}"
  # -jobs > 1 runs that many fuzzing processes over the shared corpus (fuzz-N.log in $work).
  extra=()
  [ "$jobs" -le 1 ] || extra=(-jobs="$jobs" -workers="$jobs")
  if (cd "$work" && "$exe" "${limit[@]}" "${extra[@]}" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
        -dict="$src/$h.dict" -artifact_prefix="$work/artifacts/" -print_final_stats=1 \
        "$work/corpus" "$src/corpus/$h") > "$work/campaign.log" 2>&1; then
    grep -E '^(#[0-9]+[[:space:]]+DONE|stat::number_of_executed_units|Done )' "$work/campaign.log" | tail -3
  else
    echo "$h: FOUND SOMETHING, see $work/campaign.log and $work/artifacts/" >&2
    tail -30 "$work/campaign.log" >&2
    failed=1
  fi
done
exit $failed
