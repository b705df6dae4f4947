#!/usr/bin/env bash
# The whole test suite. Installs what the tests need that cargo does not
# (nothing downloads at build or run time: only here, from the registries).
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --all-targets
# The rule-pack snapshot tests, as users run them.
cargo run --quiet -- test rules/tests
