#!/usr/bin/env bash
# The Python package's tests: builds crates/python (debug profile, sharing the test build's
# artifacts), lays the package out as its wheel would (target/pytest-pkg/wiresort) and runs pytest
# on tests/python with third_party/venv's interpreter (scripts/setup.sh installs its tools).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$ROOT"
cargo build --locked -p wiresort-python -p wiresort-cli
PKG=target/pytest-pkg
rm -rf "$PKG.tmp" && mkdir -p "$PKG.tmp/wiresort"
cp crates/python/python/wiresort/*.py crates/python/python/wiresort/*.pyi crates/python/python/wiresort/py.typed "$PKG.tmp/wiresort/"
cp target/debug/lib_native.so "$PKG.tmp/wiresort/_native.abi3.so"
rm -rf "$PKG" && mv "$PKG.tmp" "$PKG"
PYTHONPATH="$ROOT/$PKG" WIRESORT_BIN="$ROOT/target/debug/wiresort" \
  third_party/venv/bin/python -m pytest -q -p no:cacheprovider tests/python "$@"
