#!/bin/bash
# The study's caching, on a copy of a finished ci study (run by `make -f Makefile.study
# test` after the ci study): a finished study is up to date; a changed parameter, a
# removed intermediate file and a failed stage re-run exactly what they invalidate, and a
# failed stage leaves no target behind.
#
#   bash tests/scripts/test_study_cache.sh [BUILD]
set -u
BUILD=${1:-build}
SRC=results/ci
[ -s $SRC/report.md ] || { echo "test_study_cache: run the ci study first ($SRC/report.md missing)" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$TMP/ci"
cp -a $SRC/. "$TMP/ci/"    # keeps the time stamps
MAKE_STUDY=(make --no-print-directory -f Makefile.study STUDY=ci RESULTS="$TMP" BUILD="$BUILD")
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
# The stage outputs make would write: the targets of the echo lines of `make -n`.
# (The figures-and-report rule names the study's folder: shown as report.md.)
planned() { "${MAKE_STUDY[@]}" -n "$@" 2>/dev/null | sed -n 's/^echo "percola: [a-z ]* -> \(.*\)" >&2$/\1/p' |
              sed -e "s|^$TMP/ci/||" -e 's|^$|report.md|' | sort; }

# 1. A finished study re-run does nothing.
"${MAKE_STUDY[@]}" -q all || fail "a finished ci study is not up to date (make -q)"

# 2. One parameter changed (the R = 8 shear options): exactly the R = 8 shear runs, the fit
#    and the report.
got=$(planned all SHEAR_OPTS_R8=--trap-fraction=0.11)
want=$( (ls "$TMP/ci/cache" | grep '^shear-base-R8-.*\.h5$' | sed 's|^|cache/|'; echo cache/fit.h5; echo report.md) | sort)
[ "$got" = "$want" ] || fail "changing SHEAR_OPTS_R8 re-runs
$got
instead of
$want"
# Back to the preset's value: the stamp changes back, so those targets are due once more
# (make cannot know the files were made with that text), and nothing else is.
got=$(planned all)
[ "$got" = "$want" ] || fail "restoring SHEAR_OPTS_R8 re-runs
$got
instead of
$want"
"${MAKE_STUDY[@]}" -q all 2>/dev/null && fail "make -q says up to date after a parameter changed"
cp -a $SRC/. "$TMP/ci/"    # the finished study again (stamps included)

# 3. An intermediate removed (the gd* = 0.2 bed): it, the shear runs on it, the fit and
#    the report.
rm -f "$TMP/ci/cache/eq-base-gd0.2.h5"
got=$(planned all)
want=$(printf '%s\n' cache/eq-base-gd0.2.h5 cache/shear-base-R3-gd0.2-base.h5 cache/shear-base-R8-gd0.2-base.h5 \
         cache/fit.h5 report.md | sort)
[ "$got" = "$want" ] || fail "removing eq-base-gd0.2.h5 re-runs
$got
instead of
$want"

# 4. A failing stage (LAUNCH=false stands for a crash) leaves neither its output nor its
#    JSON line, and make fails; the other targets stay.
"${MAKE_STUDY[@]}" all LAUNCH=false > "$TMP/fail.log" 2>&1 && fail "make succeeded although every stage failed"
[ -e "$TMP/ci/cache/eq-base-gd0.2.h5" ] && fail "a failed stage left its output behind"
[ -e "$TMP/ci/cache/eq-base-gd0.2.h5.json" ] && fail "a failed stage left its JSON line behind"
ls "$TMP/ci/cache"/*.tmp > /dev/null 2>&1 && fail "a failed stage left a temporary file behind"
[ -s "$TMP/ci/cache/eq-base-gd0.1.h5" ] || fail "a failed stage removed another target"
grep -q "percola: equilibrate failed for" "$TMP/fail.log" || fail "the failure does not name the stage and target"

if [ $failures -gt 0 ]; then echo "study cache: $failures check(s) failed" >&2; exit 1; fi
echo "study cache: up to date when finished; a changed parameter, a removed file and a failed stage re-run exactly what they invalidate"
