#!/usr/bin/env bash
# The dependency check of the house (docs/design.md): includes run one way along the pipeline,
#   error.hpp < io, kernels < world < chain < tree < planning < local < control < quadrotor,
# so no file of a lower layer includes a header of a higher one. Reads every #include
# "dwplan/<layer>/..." in core/<layer>/, core/include/dwplan/<layer>/ and kernels/; exits 1 and
# names each offending file:line when a lower layer includes a higher one (or an unknown layer).
set -euo pipefail
cd "$(dirname "$0")/.."

declare -A rank=([io]=0 [kernels]=0 [world]=1 [chain]=2 [tree]=3 [planning]=4 [local]=5
                 [control]=6 [quadrotor]=7)
status=0
check_dir() {  # check_dir LAYER DIR
  local layer=$1 dir=$2 own=${rank[$1]}
  while IFS=: read -r file line text; do
    local target
    target=$(sed -E 's|.*#include [<"]dwplan/([a-z_]+)/.*|\1|' <<<"$text")
    if [[ -z ${rank[$target]+x} ]]; then
      echo "check_layering: ${file}:${line}: unknown layer '${target}' in: ${text}"
      status=1
    elif ((rank[$target] > own)) || { [[ $layer != "$target" ]] && ((rank[$target] == own)); }; then
      echo "check_layering: ${file}:${line}: layer '${layer}' includes higher layer '${target}': ${text}"
      status=1
    fi
  done < <(grep -rnE '#include [<"]dwplan/[a-z_]+/' "$dir" || true)
}
for layer in "${!rank[@]}"; do
  if [[ $layer == kernels ]]; then
    check_dir kernels kernels
  else
    [[ -d core/$layer ]] && check_dir "$layer" "core/$layer"
    [[ -d core/include/dwplan/$layer ]] && check_dir "$layer" "core/include/dwplan/$layer"
  fi
done
# error.hpp is the base of every layer and includes none of them.
if grep -nE '#include [<"]dwplan/' core/include/dwplan/error.hpp; then
  echo "check_layering: core/include/dwplan/error.hpp must include no dwplan header"
  status=1
fi
if ((status == 0)); then echo "check_layering: includes run one way (${#rank[@]} layers)"; fi
exit $status
