#!/usr/bin/env bash
# Writes the real-log excerpt that the tests of every clone use:
# crates/prism-cli/tests/fixtures/intel-excerpt-corrected.log.gz, the header and the first 300
# FLASER scans (with the lines between them) of ../shared/data/carmen/intel-corrected.log.gz.
# Deterministic: gzip without a name or time stamp.
set -euo pipefail
cd "$(dirname "$0")/.."
source=../shared/data/carmen/intel-corrected.log.gz
out=crates/prism-cli/tests/fixtures/intel-excerpt-corrected.log.gz
zcat "$source" | awk '$1 == "FLASER" { n++ } n <= 300 { print }' | gzip -9n > "$out"
echo "wrote $out ($(stat -c %s "$out") bytes)"
