#!/usr/bin/env bash
# The one test command (README "Tests"): Rust formatting, lints and tests, then Python lints, the
# native stub check and pytest. Run it inside the environment where grancd is installed.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
cargo test --workspace
ruff check python tests bench
python -m mypy.stubtest grancd._core
# pytest exits 5 when it collects nothing; with `set -e` that fails the run, as it should.
python -m pytest -q "$@"
