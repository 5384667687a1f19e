#!/usr/bin/env bash
# scripts/check-includes must fail on an include from calib/ into devices/.
set -u
src=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp -r "$src/calib" "$src/core" "$tmp/"
echo '#include "devices/nodes/link.hpp"' >>"$tmp/calib/recording.hpp"
out=$("$src/scripts/check-includes" "$tmp" 2>&1)
rc=$?
expected='calib/recording.hpp:'
[[ $rc -eq 1 && $out == *"$expected"*'includes "devices/nodes/link.hpp": calib may include only core, calib'* ]] || {
  echo "check-includes did not refuse calib -> devices (exit $rc): $out"
  exit 1
}
echo "refused as it should: $out"
