#!/usr/bin/env bash
# The one test command (README "Tests"): Rust formatting, lints and tests, then Python lints, the
# native stub check, the documentation build and pytest. Run it inside the environment where
# grancd is installed.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
cargo test --workspace
ruff check python tests bench docs
python -m mypy.stubtest grancd._core
# The documentation site, strict: a broken link or anchor, a docstring reference that does not
# resolve or a configuration key without its reference entry fails the run. Built to a temporary
# directory; nothing is committed.
site="$(mktemp -d)"
trap 'rm -rf "$site"' EXIT
NO_MKDOCS_2_WARNING=1 python -m mkdocs build --strict --quiet --site-dir "$site"
# pytest exits 5 when it collects nothing; with `set -e` that fails the run, as it should.
python -m pytest -q "$@"
