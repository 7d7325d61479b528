#!/usr/bin/env bash
# Regenerates the accuracy references in datasets/regression/ (issue 4) on purpose: builds the
# release preset and runs the regression tests in regeneration mode. Review `git diff
# datasets/regression` before committing: every changed number is a changed result.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release --target regression_tests
DWPLAN_REGENERATE_REFERENCES=1 build/release/tests/regression_tests
echo "references written to datasets/regression/ — review with: git diff datasets/regression"
