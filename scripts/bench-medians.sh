#!/usr/bin/env bash
# Prints the median of every criterion benchmark of `Monitor::step`, in µs.
# Run `cargo bench -p rollguard-core --bench step` first.
set -euo pipefail
cd "$(dirname "$0")/.."
for f in target/criterion/step_*/new/estimates.json; do
  name=$(basename "$(dirname "$(dirname "$f")")")
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print('%-56s %8.3f us' % (sys.argv[2], d['median']['point_estimate']/1000))" "$f" "$name"
done
