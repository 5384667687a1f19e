#!/usr/bin/env bash
# `cmake --install` into a fresh prefix, then the installed calbench finds its
# own procedures and profiles (BIN/../share/calbench), not the source tree's.
set -euo pipefail
build=$1
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
cmake --install "$build" --prefix "$prefix" >/dev/null
unset CALBENCH_DATA CALBENCH_PROFILES
cd "$prefix"
fail() { echo "install test: $*" >&2; exit 1; }
for f in bin/calbench libexec/calbench/libcalbench_full.so libexec/calbench/libcalbench_station.so \
         share/calbench/procedures/paper.yaml share/calbench/procedures/full-short.yaml \
         share/calbench/profiles/witmotion-wt901c-485.yaml lib/udev/rules.d/60-calbench-nodes.rules \
         share/bash-completion/completions/calbench share/doc/calbench/README.md share/doc/calbench/procedures.md; do
  [[ -e $f ]] || fail "$f is not installed"
done
"$prefix/bin/calbench" procedures --json | grep -q "\"file\": \"$prefix/share/calbench/procedures/paper.yaml\"" ||
  fail "paper is not found under the prefix: $("$prefix/bin/calbench" procedures --json)"
"$prefix/bin/calbench" profiles --json | grep -q "\"file\": \"$prefix/share/calbench/profiles/witmotion-wt901c-485.yaml\"" ||
  fail "witmotion-wt901c-485 is not found under the prefix"
# The run fits the full model with the installed solver module, not the build tree's.
LD_DEBUG=files "$prefix/bin/calbench" run full-short --sim 1 --out "$prefix/s" 2>"$prefix/ld.log" >/dev/null ||
  fail "the installed calbench could not run full-short: $(grep -v 'file=\|^ *[0-9]*:\s*$' "$prefix/ld.log" | tail -5)"
grep -q "file=$prefix/libexec/calbench/libcalbench_full.so" "$prefix/ld.log" ||
  fail "the run did not load $prefix/libexec/calbench/libcalbench_full.so: $(grep -o 'file=[^ ]*calbench_[a-z]*.so' "$prefix/ld.log" | sort -u)"
grep -q "\"file\": \"$prefix/share/calbench/procedures/full-short.yaml\"" "$prefix/s/manifest.json" ||
  fail "the session did not run the installed procedure"
# The completion script loads and completes subcommands.
out=$(bash -c "source share/bash-completion/completions/calbench; COMP_WORDS=('$prefix/bin/calbench' 're'); COMP_CWORD=1; _calbench; echo \${COMPREPLY[*]}")
[[ $out == *report* && $out == *resume* ]] || fail "completion of 're' gave '$out'"
echo "installed under a prefix: runs its own procedures, profiles and modules; completion works"
