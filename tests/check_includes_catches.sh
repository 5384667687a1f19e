#!/usr/bin/env bash
# scripts/check-includes must refuse what it guards, each planted in a copy of the tree:
#   calib-to-devices   an include from calib/ into devices/ (a layer pointing up)
#   bench-to-app       an include from bench/ of the application's headers (app/)
#   cli11-in-serve     CLI11 included by a library (only app/ parses options)
set -u
src=$1
case=${2:-calib-to-devices}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
case $case in
  calib-to-devices)
    cp -r "$src/calib" "$src/core" "$tmp/"
    echo '#include "devices/nodes/link.hpp"' >>"$tmp/calib/recording.hpp"
    expected='calib/recording.hpp:'*'includes "devices/nodes/link.hpp": calib may include only core, calib' ;;
  bench-to-app)
    cp -r "$src/bench" "$src/app" "$src/core" "$tmp/"
    echo '#include "app/commands.hpp"' >>"$tmp/bench/engine/engine.cpp"
    expected='bench/engine/engine.cpp:'*'includes "app/commands.hpp": bench may include only core, calib, devices, reports, store, bench' ;;
  cli11-in-serve)
    cp -r "$src/serve" "$src/core" "$tmp/"
    echo '#include <CLI/CLI.hpp>' >>"$tmp/serve/station.cpp"
    expected='serve/station.cpp:'*': includes CLI11: only the command line (app/) parses options' ;;
  *) echo "unknown case $case" >&2; exit 2 ;;
esac
out=$("$src/scripts/check-includes" "$tmp" 2>&1)
rc=$?
# shellcheck disable=SC2053  # $expected is a pattern
[[ $rc -eq 1 && $out == *$expected* ]] || {
  echo "check-includes did not refuse $case (exit $rc): $out"
  exit 1
}
echo "refused as it should: $out"
