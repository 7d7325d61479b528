#!/usr/bin/env bash
# Fails if any C++ source differs from what clang-format (.clang-format) would write.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.hpp' '*.cpp' '*.h' '*.cc' 2>/dev/null || true)
[ ${#files[@]} -eq 0 ] && { echo "check_format: no sources"; exit 0; }
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  echo "check_format: formatted ${#files[@]} files"
  exit 0
fi
bad=0
for f in "${files[@]}"; do
  if ! clang-format --dry-run --Werror "$f" >/dev/null 2>&1; then
    echo "check_format: $f is not clang-formatted (run scripts/check_format.sh --fix)"
    bad=1
  fi
done
[ $bad -eq 0 ] && echo "check_format: ${#files[@]} files ok"
exit $bad
