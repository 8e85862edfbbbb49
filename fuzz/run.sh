#!/usr/bin/env bash
# Builds the fuzz targets and runs them: `./run.sh [SECONDS] [TARGET...]` (default 30 s each,
# every target in Cargo.toml). Installs cargo-fuzz if it is missing; needs the nightly
# toolchain (`rustup toolchain install nightly`). Each target starts from its committed seeds
# in seeds/TARGET (copied into the working corpus corpus/TARGET, which is not committed) and stops at the first
# crash, which libFuzzer saves under artifacts/TARGET; the script then exits non-zero.
set -euo pipefail
cd "$(dirname "$0")"
seconds=${1:-30}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | tail -n +2)
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi
# No sanitizer: the code these targets reach is safe Rust but for one u8-to-i8 slice cast
# (overflow checks and debug assertions stay on); uninstrumented, it builds and runs faster.
flags=(--sanitizer none --debug-assertions)
cargo +nightly fuzz build "${flags[@]}"
for t in "${targets[@]}"; do
  work="corpus/$t"
  mkdir -p "$work" "artifacts/$t"
  for seed in seeds/"$t"/*; do
    [ -e "$work/$(basename "$seed")" ] || cp "$seed" "$work/"
  done
  echo "=== fuzz $t for ${seconds}s"
  cargo +nightly fuzz run "${flags[@]}" "$t" "$work" -- \
    -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1
done
