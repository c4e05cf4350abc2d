#!/usr/bin/env bash
# Instructions per `Monitor::step` call for every benchmark case, counted by
# callgrind (independent of machine load, unlike criterion's times).
# Usage: scripts/step-instructions.sh [CALLS] (default 200; the count
# covers every call, the first included).
set -euo pipefail
cd "$(dirname "$0")/.."
calls=${1:-200}
CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1} cargo build --quiet --release -p rollguard-core --example step_profile
bin=target/release/examples/step_profile
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for case in $("$bin" list); do
  f="$out/$(echo "$case" | tr / _).out"
  valgrind --tool=callgrind --callgrind-out-file="$f" --toggle-collect='*run_one*' \
    "$bin" "$case" "$calls" > /dev/null 2> "$out/log"
  ir=$(sed -n 's/^summary: *//p' "$f")
  printf '%-28s %10d instructions/call\n' "$case" $((ir / calls))
done
