#!/usr/bin/env bash
# Validates every Kubernetes manifest in scripts/k8s/ against the API schemas of every Kubernetes
# version the manifests claim (1.29 and later: see indexed-job.yaml) with kubernetes-validate
# --strict (unknown fields are errors too). PyPI's kubernetes-validate package carries the schemas
# (1.25 to 1.37 in version 1.37.0); it is pip-installed into a cached venv. When that install
# fails (no network), this says so loudly and exits 0: the manifests are then NOT validated.
# Exit 1 when a manifest does not validate against one of the versions.
#
# Environment: GEN_DATASET_CACHE   where the venv lives [${XDG_CACHE_HOME:-~/.cache}/gen-dataset]
set -euo pipefail
cd "$(dirname "$0")/../.."
package_version=1.37.0
# The versions the manifests claim: from 1.29 (backoffLimitPerIndex and podReplacementPolicy on
# by default) to the newest the package has schemas for.
kube_versions="1.29.0 1.30.0 1.31.0 1.32.0 1.33.0 1.34.0 1.35.0 1.36.0 1.37.0"
cache=${GEN_DATASET_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gen-dataset}
venv=$cache/kubernetes-validate-$package_version
if [ ! -x "$venv/bin/kubernetes-validate" ]; then
  rm -rf "$venv"
  mkdir -p "$cache"
  if ! { python3 -m venv "$venv" &&
         "$venv/bin/pip" install --quiet --disable-pip-version-check \
           "kubernetes-validate==$package_version"; }; then
    rm -rf "$venv"
    echo "WARNING: could not install kubernetes-validate==$package_version (pip): the manifests in scripts/k8s/ are NOT VALIDATED" >&2
    exit 0
  fi
fi
validate=$venv/bin/kubernetes-validate
shopt -s nullglob
manifests=(scripts/k8s/*.yaml)
[ "${#manifests[@]}" -gt 0 ] || { echo "validate-k8s: no manifest in scripts/k8s/" >&2; exit 1; }
echo "kubernetes-validate $("$validate" --version) on ${manifests[*]}"
failed=0
for v in $kube_versions; do
  # --quiet prints only failures and warnings; a version without schemas is an error too.
  if ! "$validate" --strict --quiet -k "$v" "${manifests[@]}"; then
    echo "validate-k8s: NOT valid for Kubernetes $v" >&2
    failed=1
  fi
done
[ "$failed" = 0 ] || exit 1
echo "kubernetes-validate: ${#manifests[@]} manifests valid for Kubernetes $kube_versions"
