#!/usr/bin/env bash
# The test suite; expects scripts/setup.sh to have run and build/env.sh to be sourced.
set -euo pipefail
cd "$PROJECT_ROOT"
echo "== cargo fmt --check, cargo clippy -D warnings =="
cargo fmt --all --check
cargo clippy --release --workspace --all-targets --quiet -- -D warnings
echo "== cargo doc -D warnings (the public docs, and the private items' for the developers) =="
RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --workspace --quiet
RUSTDOCFLAGS="-D warnings --document-private-items" cargo doc --release --no-deps --workspace --quiet
echo "== cargo test (release) =="
cargo test --release --workspace --quiet
echo "== pytest =="
# both cores: modules (and the case A modules together) stay whole in one worker, see
# tests/conftest.py; a plain `pytest tests` gives the same results serially
.venv/bin/python -m pytest -q -n 2 --dist loadgroup tests "$@"
