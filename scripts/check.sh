#!/usr/bin/env bash
# Pre-commit check: the same gates as .ci/run (formatting, lints and tests with the `hdf5`
# feature, docs), without the fuzzing step and the release build of the demo. Needs the system
# libhdf5 (`apt-get install libhdf5-dev pkg-config`), as CI installs it.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! pkg-config --exists hdf5 2>/dev/null; then
    echo "error: libhdf5 not found (apt-get install libhdf5-dev pkg-config); the hdf5 feature is part of the check" >&2
    exit 2
fi
FEATURES="nlos-cli/hdf5"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --features "$FEATURES" -- -D warnings
cargo test --workspace --features "$FEATURES"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --features "$FEATURES"
