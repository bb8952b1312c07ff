#!/usr/bin/env bash
# The test suite; expects scripts/setup.sh to have run and build/env.sh to be sourced.
set -euo pipefail
cd "$PROJECT_ROOT"
echo "== cargo test (release) =="
cargo test --release --workspace --quiet
echo "== pytest =="
.venv/bin/python -m pytest -q tests "$@"
