#!/usr/bin/env bash
# Runs every libFuzzer target (fuzz/) for SECONDS each and prints a results table:
#   scripts/fuzz.sh SECONDS [TARGET...]
# Builds the fuzz targets in build-asan (the `sanitize` preset: clang, ASan + UBSan +
# libFuzzer, shared with scripts/sanitize.sh). Each target starts from its committed seed
# corpus (fuzz/corpus/TARGET, not modified) and works in build-asan/work/TARGET; a failing
# input is left there as crash-*, timeout-* or oom-*.
# An "internal error" is an exception other than iss::InputError (fuzz/fuzz_common.h),
# counted apart from other crashes. Exit status 1 when any target found anything.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:?usage: scripts/fuzz.sh SECONDS [TARGET...]}
shift
TARGETS=("$@")
[ ${#TARGETS[@]} -eq 0 ] && TARGETS=(fuzz_image fuzz_symbols fuzz_frames fuzz_budget fuzz_nsp_script fuzz_nsp_uart fuzz_cpu)
B=build-asan
[ -f $B/build.ninja ] || cmake --preset sanitize >/dev/null
cmake --build $B -j2 --target "${TARGETS[@]}" >/dev/null
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export ASAN_OPTIONS=detect_leaks=0
found=0
printf '| target | seconds | inputs tried | corpus | crashes | hangs | internal errors |\n|---|---|---|---|---|---|---|\n' >$B/fuzz_table.md
for t in "${TARGETS[@]}"; do
  w=$B/work/$t
  rm -rf "$w" && mkdir -p "$w/corpus"
  cp fuzz/corpus/$t/* "$w/corpus/"
  # -timeout: one input running 10 s is a hang; -rss_limit_mb: unbounded allocation.
  (cd "$w" && ../../fuzz/$t corpus -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
       -print_final_stats=1 -artifact_prefix=./ >log.txt 2>&1) || true
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$w/log.txt" | grep -o '[0-9]*$' || echo "?")
  corpus=$(ls "$w/corpus" | wc -l)
  crashes=$(ls "$w" | grep -c '^crash-\|^oom-\|^leak-' || true)
  hangs=$(ls "$w" | grep -c '^timeout-' || true)
  internal=$(grep -c 'internal error (not an InputError)' "$w/log.txt" || true)
  [ "$internal" -gt 0 ] && crashes=$((crashes - internal < 0 ? 0 : crashes - internal))
  [ $((crashes + hangs + internal)) -gt 0 ] && found=1
  printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$t" "$SECONDS_EACH" "$runs" "$corpus" "$crashes" "$hangs" "$internal" \
    | tee -a $B/fuzz_table.md
done
echo
cat $B/fuzz_table.md
exit $found
