#!/bin/bash
# The study's caching, on a copy of a finished ci study (run by `make -f Makefile.study
# test` after the ci study): a finished study is up to date; a changed parameter, a
# removed intermediate file and a failed stage re-run exactly what they invalidate, and a
# failed stage leaves no target behind; `status` counts a stale target as not done; a
# checkpoint older than its target's options is not resumed; and make deletes no stage
# executable.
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
# The stage executables CMake builds into $BUILD/bin, and any other percola-* there now:
# the ci study left every one in place (make deletes none as an intermediate file), and so
# do the makes below (check 8).
EXES=$( (printf "$BUILD/bin/percola-%s\n" prepare equilibrate shear throats fit; ls -d "$BUILD"/bin/percola-* 2>/dev/null) | sort -u)
for e in $EXES; do [ -x "$e" ] || fail "$e is missing after the ci study"; done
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

cp -a $SRC/. "$TMP/ci/"    # the finished study again

# 5. `status`: all done when finished; a stamp newer than its targets (the throats' options)
#    makes them, and what depends on them, stale, not done.
st=$("${MAKE_STUDY[@]}" status 2>&1)
echo "$st" | grep -Eq '^study ci: ([0-9]+) done, 0 stale \(to re-run\), 0 running \(checkpoint present\), 0 still to do, of \1$' ||
  fail "status of the finished ci study: $st"
touch "$TMP/ci/cache/options/throats"
got=$("${MAKE_STUDY[@]}" status 2>&1 | sed -n 's/^stale: //p' | sed -e "s|^$TMP/ci/||" | sort)
want=$(printf '%s\n' cache/throats-base-gd0.1.h5 cache/fit.h5 report.md | sort)
[ "$got" = "$want" ] || fail "after the throats' stamp changed, status lists as stale
$got
instead of
$want"
cp -a $SRC/. "$TMP/ci/"

# 6. An edited preset (the R = 8 shear options: the same value once more, which changes the
#    stamp, not the run) while a checkpoint of an R = 8 shear run is left from before: make
#    removes the checkpoint, says so, and the stage starts afresh (a planted non-HDF5
#    checkpoint that reached it would make its --resume fail).
T=$TMP/ci/cache/shear-base-R8-static-base.h5
echo "not a checkpoint" > "$T.ckpt.h5"
touch -r "$T" "$T.ckpt.h5"    # written before the edit
"${MAKE_STUDY[@]}" "$T" SHEAR_OPTS_R8='--active-fines 8' > "$TMP/edit.log" 2>&1 ||
  fail "after an edited preset, a stale checkpoint made the stage fail: $(tail -n 3 "$TMP/edit.log")"
grep -Fxq "percola: options or input of $T changed since its checkpoint; starting afresh" "$TMP/edit.log" ||
  fail "no message that the stale checkpoint of $T was dropped"
[ -e "$T.ckpt.h5" ] && fail "the stale checkpoint of $T is still there"
[ "$T" -nt "$TMP/ci/cache/options/shear-base-R8" ] || fail "$T was not re-made after its options changed"

# 7. A checkpoint newer than the options and the input of its target is kept for the stage
#    to resume (LAUNCH=true stands for the stage, so that the planted file is not read).
cp -a $SRC/. "$TMP/ci/"
touch "$TMP/ci/cache/options/shear-base-R8"
echo "not a checkpoint" > "$T.ckpt.h5"
"${MAKE_STUDY[@]}" "$T" LAUNCH=true > "$TMP/keep.log" 2>&1 || fail "make failed with LAUNCH=true: $(tail -n 3 "$TMP/keep.log")"
[ -e "$T.ckpt.h5" ] || fail "a checkpoint newer than the options and input of $T was removed"
grep -q "changed since its checkpoint" "$TMP/keep.log" && fail "a current checkpoint was reported as stale"
rm -f "$T.ckpt.h5"

# 8. The stage executables are all still there.
for e in $EXES; do [ -x "$e" ] || fail "$e is missing after the makes of this test"; done

if [ $failures -gt 0 ]; then echo "study cache: $failures check(s) failed" >&2; exit 1; fi
echo "study cache: up to date when finished; a changed parameter, a removed file and a failed stage re-run exactly what they invalidate; status counts stale targets; a stale checkpoint is dropped; no executable deleted"
