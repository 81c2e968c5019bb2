#!/usr/bin/env bash
# The Python package's tests: a virtual environment in target/pyenv (made once), the
# extension built into it by maturin in the dev profile (after `cargo test` it reuses the
# engine's build in target/), then pytest. Run from anywhere; python3 ≥ 3.9 needed.
set -euo pipefail
cd "$(dirname "$0")/.."
env=target/pyenv
if [ ! -x "$env/bin/python" ]; then
  python3 -m venv "$env"
fi
"$env/bin/python" -m pip install -q --disable-pip-version-check \
  "maturin>=1.5,<2" "polars>=1.0" "numpy>=1.22" "pandas>=1.5" "pytest>=7"
# The command line the tests compare with, as the engine's test build makes it (a no-op
# after `cargo test --features parquet`; `cargo build` resolves the dependencies without
# the test's and would compile the engine again).
cargo test -q --features parquet --no-run
VIRTUAL_ENV="$PWD/$env" PATH="$PWD/$env/bin:$PATH" \
  "$env/bin/maturin" develop -q -m python/Cargo.toml
"$env/bin/python" -m pytest -q python/tests
