#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 60), one after another,
# from the committed seed corpus (fuzz/corpus/<target>) into a work corpus
# under fuzz/target/work; a crash, leak or timeout stops with its input in
# fuzz/artifacts/<target>/. Needs a nightly toolchain and cargo-fuzz:
#   rustup toolchain install nightly && cargo install cargo-fuzz
set -euo pipefail
cd "$(dirname "$0")"
seconds="${1:-60}"
cargo +nightly fuzz build -O
for t in scene stl snapshot requests; do
  mkdir -p "target/work/$t"
  # The HDF5 library keeps a few global allocations for the process's life,
  # which LeakSanitizer reports as leaks: the snapshot target runs without it.
  leaks=1
  [ "$t" = snapshot ] && leaks=0
  echo "== $t: $seconds s"
  cargo +nightly fuzz run -O "$t" "target/work/$t" "corpus/$t" -- \
    -max_total_time="$seconds" -max_len=65536 -timeout=60 -rss_limit_mb=3072 \
    -detect_leaks="$leaks" -print_final_stats=1 2>&1 | grep -E '^(stat::|Done|==|SUMMARY)' || true
  if ls "artifacts/$t"/* >/dev/null 2>&1; then
    echo "fuzz target $t found inputs that fail: fuzz/artifacts/$t" >&2
    exit 1
  fi
done
