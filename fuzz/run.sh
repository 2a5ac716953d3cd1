#!/usr/bin/env bash
# Fuzzes every reader with cargo-fuzz (libFuzzer): installs what it needs
# (the nightly toolchain, cargo-fuzz), then runs each target in turn for
# SECONDS_PER_TARGET seconds (default 600) and prints each one's executions.
#
#   fuzz/run.sh                 every target, 10 minutes each
#   SECONDS_PER_TARGET=150 fuzz/run.sh bvh c3d
#   FUZZ_NO_BUILD=1 fuzz/run.sh ...   (the binaries as last built)
#
# New inputs go to fuzz/corpus-run/<target> (not committed); the seeds in
# fuzz/corpus/<target> are read, never written. A crash stops the run with
# its input in fuzz/artifacts/<target>/: turn it into a regression test in
# the crate's own test suite, fix the reader, run again.
set -euo pipefail
cd "$(dirname "$0")"

rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
cargo fuzz --version >/dev/null 2>&1 || cargo install cargo-fuzz --locked

ALL=(manifest imu_csv kinect_csv reference_csv bvh asf_amc c3d xsens ximu3_files ximu3_stream azure_json protocol)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${ALL[@]}")
seconds=${SECONDS_PER_TARGET:-600}

# FUZZ_NO_BUILD=1: run the binaries as last built (a long run goes on
# while the crate is edited).
if [ -z "${FUZZ_NO_BUILD:-}" ]; then
  if [ $# -eq 0 ]; then
    cargo +nightly fuzz build
  else
    for t in "${targets[@]}"; do cargo +nightly fuzz build "$t"; done
  fi
fi

triple=$(rustc +nightly -vV | sed -n 's/^host: //p')
mkdir -p logs
crashed=()
for t in "${targets[@]}"; do
  mkdir -p "corpus-run/$t" "artifacts/$t"
  start=$(date +%s)
  # The binary itself: `cargo fuzz run` would rebuild first whenever the
  # crate changed since the build above.
  if ASAN_OPTIONS=detect_odr_violation=0 "target/$triple/release/$t" \
    "corpus-run/$t" "corpus/$t" -artifact_prefix="artifacts/$t/" \
    -max_total_time="$seconds" -rss_limit_mb=1024 -print_final_stats=1 \
    > "logs/$t.log" 2>&1; then
    verdict="no crash"
  else
    verdict="CRASH (fuzz/logs/$t.log, fuzz/artifacts/$t/)"
    crashed+=("$t")
  fi
  runs=$(grep -ao 'stat::number_of_executed_units: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$' || true)
  [ -n "$runs" ] || runs=$(grep -ao '^#[0-9]*' "logs/$t.log" | tail -1 | tr -d '#')
  echo "$t: $(( $(date +%s) - start )) s, ${runs:-?} executions, $verdict"
done
[ ${#crashed[@]} -eq 0 ] || { echo "crashed: ${crashed[*]}"; exit 1; }
