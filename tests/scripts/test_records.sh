#!/bin/bash
# A study's records (scripts/records.py), on a copy of the finished ci study (run by `make -f
# Makefile.study test` after it), with one shear run killed after its third checkpoint:
# 1. `records` packs every finished run and the killed run's checkpoint, each record smaller
#    than its output, and packing twice writes the same bytes;
# 2. `records-report` from the records alone gives the fit table of the cache's study, byte
#    for byte, and lists the run still to do;
# 3. `restore` into an empty study folder remakes the beds, after which make has exactly the
#    killed run, the fit and the report to do; the run resumes from the restored checkpoint
#    and ends identical to the uninterrupted run (every summary value, the final state);
# 4. a record whose options differ from the study's now is not restored;
# 5. after a rebuild, `adopt` takes the finished outputs as done, but for those whose options
#    changed;
# 6. `chunk` stops a study after its hours and packs the records; the next chunk finishes it.
#
#   bash tests/scripts/test_records.sh [BUILD]
set -u
BUILD=${1:-build}
SRC=results/ci
[ -s $SRC/report.md ] || { echo "test_records: run the ci study first ($SRC/report.md missing)" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
study() { local r=$1; shift; make --no-print-directory -f Makefile.study STUDY=ci RESULTS="$r" BUILD="$BUILD" "$@"; }
mkdir -p "$TMP/a/ci"
cp -a $SRC/. "$TMP/a/ci/"
NAME=shear-base-R3-gd0.1-base.h5
T=$TMP/a/ci/cache/$NAME
cp "$T" "$TMP/uninterrupted.h5"
rm -f "$T" "$T.json"
PERCOLA_FAULT=renamed:3 study "$TMP/a" "$T" > "$TMP/kill.log" 2>&1 && fail "the run with PERCOLA_FAULT=renamed:3 was not killed"
[ -s "$T.ckpt.h5" ] || fail "the killed run left no checkpoint"

# 1. Pack.
study "$TMP/a" records > "$TMP/pack.log" 2>&1 || fail "records failed: $(tail -n 2 "$TMP/pack.log")"
R=$TMP/a/ci/records
[ -s "$R/in-flight/$NAME.ckpt.h5" ] || fail "the killed run's checkpoint is not in the records"
[ -e "$R/$NAME" ] && fail "the killed run has a record of a finished run"
n_out=$(ls "$TMP/a/ci/cache" | grep -v '\.ckpt\.h5$' | grep -c '^\(shear\|eq\|throats\)-.*\.h5$')
n_rec=$(ls "$R" | grep -c '^\(shear\|eq\|throats\)-.*\.h5$')
[ "$n_rec" = "$n_out" ] || fail "$n_rec records of $n_out finished shear, equilibrate and throats outputs"
for f in "$R"/shear-*.h5 "$R"/eq-*.h5; do
  [ "$(stat -c %s "$f")" -lt "$(stat -c %s "$TMP/a/ci/cache/$(basename "$f")")" ] || fail "$(basename "$f"): its record is not smaller"
done
(cd "$R" && find . -type f | sort | xargs md5sum) > "$TMP/first.md5"
study "$TMP/a" records > /dev/null 2>&1
(cd "$R" && find . -type f | sort | xargs md5sum) > "$TMP/second.md5"
cmp -s "$TMP/first.md5" "$TMP/second.md5" || fail "packing twice wrote different bytes: $(diff "$TMP/first.md5" "$TMP/second.md5" | head -n 4)"

# 1b. A budget that holds the finished runs but not the checkpoint: it is left out and named.
budget=$(awk -v b="$(du -sb --exclude=in-flight "$R" | cut -f1)" 'BEGIN { printf "%.6f", (b + 2000) / 1e6 }')
mkdir -p "$TMP/f/ci" && cp -a "$TMP/a/ci/cache" "$TMP/f/ci/"
study "$TMP/f" records RECORDS_MB=$budget > "$TMP/pack-small.log" 2>&1 || fail "records within $budget MB failed: $(tail -n 2 "$TMP/pack-small.log")"
[ -e "$TMP/f/ci/records/in-flight/$NAME.ckpt.h5" ] && fail "the checkpoint was packed over the budget"
grep -q "checkpoint of $NAME .* is left out" "$TMP/pack-small.log" || fail "pack did not say that it left the checkpoint out"
/usr/bin/python3 -c "import json,sys; m=json.load(open(sys.argv[1])); sys.exit(0 if [x['target'] for x in m['in_flight_left_out']] == [sys.argv[2]] else 1)" \
  "$TMP/f/ci/records/MANIFEST.json" "$NAME" || fail "the manifest does not name the checkpoint left out"

# 1c. A budget below the finished runs' whole records: the shear records leave out /passes and
# /trapping/duration (which nothing made from the records reads), and the fit table is the same.
full=$(find "$R" -path "$R/in-flight" -prune -o -type f ! -name MANIFEST.json -printf '%s\n' | awk '{ s += $1 } END { print s }')
mkdir -p "$TMP/g/ci" && cp -a "$TMP/a/ci/cache" "$TMP/g/ci/"
study "$TMP/g" records RECORDS_MB=$(awk -v b="$full" 'BEGIN { printf "%.6f", (b - 1) / 1e6 }') > "$TMP/pack-lean.log" 2>&1 ||
  fail "lean records within the whole records' size less a byte failed: $(tail -n 2 "$TMP/pack-lean.log")"
/usr/bin/python3 - "$TMP/g/ci/records" <<'PY' || fail "the lean records are not lean"
import glob, json, sys, h5py
m = json.load(open(sys.argv[1] + "/MANIFEST.json"))
assert m["lean"] is True, m.get("lean")
shear = glob.glob(sys.argv[1] + "/shear-*.h5")
assert shear
for f in shear:
    with h5py.File(f, "r") as h:
        assert "passes" not in h and "trapping/duration" not in h, f
        assert "passes" in h.attrs["record"] or "/passes" in str(h.attrs["record"]), f
PY
grep -q "leave out /passes" "$TMP/pack-lean.log" || fail "pack did not say that the records are lean"
"$BUILD/bin/percola-fit" $(ls "$TMP"/g/ci/records/shear-*.h5 "$TMP"/g/ci/records/throats-*.h5 | sed 's/^/--in /') \
  --table "$TMP/g/fit-lean.md" --out "$TMP/g/fit-lean.h5" --quiet > /dev/null 2>&1 || fail "percola-fit on the lean records failed"
"$BUILD/bin/percola-fit" $(ls "$R"/shear-*.h5 "$R"/throats-*.h5 | sed 's/^/--in /') \
  --table "$TMP/g/fit-full.md" --out "$TMP/g/fit-full.h5" --quiet > /dev/null 2>&1 || fail "percola-fit on the records failed"
cmp -s "$TMP/g/fit-lean.md" "$TMP/g/fit-full.md" || fail "the lean records' fit table differs"

# 2. The report from the records alone.
mkdir -p "$TMP/b/ci" && cp -a "$R" "$TMP/b/ci/records"
study "$TMP/b" records-report > "$TMP/report.log" 2>&1 || fail "records-report failed: $(tail -n 3 "$TMP/report.log")"
# The fit table of the cache's study (without the killed run), made from the cache.
mkdir -p "$TMP/c" && "$BUILD/bin/percola-fit" $(ls "$TMP"/a/ci/cache/shear-*.h5 "$TMP"/a/ci/cache/throats-*.h5 | grep -v '\.ckpt\.h5$' | sed 's/^/--in /') \
  --table "$TMP/c/fit.md" --out "$TMP/c/fit.h5" --quiet > /dev/null 2>&1 || fail "percola-fit on the cache failed"
cmp -s "$TMP/b/ci/fit.md" "$TMP/c/fit.md" || fail "the fit table from the records differs from the cache's: $(diff "$TMP/b/ci/fit.md" "$TMP/c/fit.md" | head -n 6)"
grep -q "^## Missing inputs" "$TMP/b/ci/report.md" && grep -q "$NAME" "$TMP/b/ci/report.md" ||
  fail "the report from the records does not list the run still to do"

# 3. Restore into an empty study folder, then go on.
mkdir -p "$TMP/d/ci" && cp -a "$R" "$TMP/d/ci/records"
study "$TMP/d" restore > "$TMP/restore.log" 2>&1 || fail "restore failed: $(tail -n 3 "$TMP/restore.log")"
got=$(study "$TMP/d" -n all 2>/dev/null | sed -n 's/^echo "percola: [a-z ]* -> \(.*\)" >&2$/\1/p' | sed "s|^$TMP/d/ci/||" | sort)
want=$(printf '%s\n' "cache/$NAME" cache/fit.h5 "" | sort)
[ "$got" = "$want" ] || fail "after restore make would run
$got
instead of
$want"
D=$TMP/d/ci/cache/$NAME
[ -s "$D.ckpt.h5" ] || fail "restore did not put the checkpoint back"
study "$TMP/d" "$D" > "$TMP/resume.log" 2>&1 || fail "the restored run failed: $(tail -n 3 "$TMP/resume.log")"
grep -q "changed since its checkpoint" "$TMP/resume.log" && fail "the restored checkpoint was dropped as stale"
/usr/bin/python3 - "$TMP/uninterrupted.h5" "$D" <<'EOF' || fail "the resumed run differs from the uninterrupted one"
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
sa, sb = dict(a["summary"].attrs), dict(b["summary"].attrs)
bad = [k for k in sa if k not in ("cpu_seconds", "wall_seconds") and (k not in sb or str(sa[k]) != str(sb[k]))]
for name in ("particles/position", "particles/velocity", "passes/exit_time", "trajectory/fine_position"):
    if not np.array_equal(a[name][()], b[name][()], equal_nan=True):
        bad.append(name)
if bad:
    print("differ:", bad, file=sys.stderr)
    sys.exit(1)
EOF

# 4. Options changed since the records were made: that run is left out (make runs it afresh).
mkdir -p "$TMP/e/ci" && cp -a "$R" "$TMP/e/ci/records"
study "$TMP/e" restore SHEAR_OPTS_R8=--trap-fraction=0.11 > "$TMP/restore-edit.log" 2>&1 ||
  fail "restore with edited options failed: $(tail -n 3 "$TMP/restore-edit.log")"
n8=$(ls "$TMP/e/ci/cache" | grep -c '^shear-base-R8-.*\.h5$')
n3=$(ls "$TMP/e/ci/cache" | grep -c '^shear-base-R3-.*\.h5$')
[ "$n8" = 0 ] && [ "$n3" -gt 0 ] || fail "with SHEAR_OPTS_R8 edited, restore put back $n8 R = 8 runs and $n3 R = 3 runs"
grep -q "differ from the study's now" "$TMP/restore-edit.log" || fail "restore did not say why it left the R = 8 runs out"

# 5. `adopt`: executables rebuilt (newer than every output, on a copy of them) make the
#    finished study stale; adopt takes its outputs as done again, so that make has only the
#    fit, the report and the killed run to do, and that run resumes from its checkpoint; an
#    output whose options changed since is not adopted.
B=$TMP/build-copy
mkdir -p "$B" && cp -a "$BUILD/bin" "$B/bin" && cp -a "$BUILD"/plan-calibration.json "$B/" 2>/dev/null
touch "$B/.setup-done" "$B/.built"
mkdir -p "$TMP/f/ci" && cp -a $SRC/. "$TMP/f/ci/"
adopt_make() { make --no-print-directory -f Makefile.study STUDY=ci RESULTS="$TMP/f" BUILD="$B" "$@"; }
F=$TMP/f/ci/cache/$NAME
rm -f "$F" "$F.json"
PERCOLA_FAULT=renamed:3 adopt_make "$F" > /dev/null 2>&1 && fail "the run with PERCOLA_FAULT=renamed:3 was not killed (adopt)"
sleep 0.01; touch "$B/.built" "$B"/bin/percola-*
n_stale=$(adopt_make -n all 2>/dev/null | grep -c '^echo "percola: [a-z]* -> ')
[ "$n_stale" -gt 10 ] || fail "rebuilt executables left only $n_stale stage runs to do (expected every one)"
touch "$TMP/f/ci/cache/options/shear-base-R8"
adopt_make adopt > "$TMP/adopt.log" 2>&1 || fail "adopt failed: $(tail -n 3 "$TMP/adopt.log")"
got=$(adopt_make -n all 2>/dev/null | sed -n 's/^echo "percola: [a-z ]* -> \(.*\)" >&2$/\1/p' | sed "s|^$TMP/f/ci/||" | sort)
want=$( (ls "$TMP/f/ci/cache" | grep '^shear-base-R8-.*\.h5$' | sed 's|^|cache/|'; echo "cache/$NAME"; echo cache/fit.h5; echo) | sort)
[ "$got" = "$want" ] || fail "after adopt make would run
$got
instead of
$want"
adopt_make "$F" > "$TMP/adopt-resume.log" 2>&1 || fail "the killed run failed after adopt: $(tail -n 3 "$TMP/adopt-resume.log")"
grep -q "changed since its checkpoint" "$TMP/adopt-resume.log" && fail "adopt left the killed run's checkpoint stale (dropped)"

# 6. `chunk`: the R = 3 runs removed, a chunk of 3.6 s of wall time stops the study in mid-run
#    and packs the records; the next chunk finishes it, every run identical to the uninterrupted one.
mkdir -p "$TMP/g/ci" && cp -a $SRC/. "$TMP/g/ci/" && rm -f "$TMP"/g/ci/cache/shear-base-R3-*
study "$TMP/g" chunk HOURS=0.001 > "$TMP/chunk1.log" 2>&1
grep -q "chunk of ci stopped after 0.001 h" "$TMP/chunk1.log" || fail "the first chunk did not stop: $(tail -n 3 "$TMP/chunk1.log")"
[ -s "$TMP/g/ci/records/MANIFEST.json" ] || fail "the first chunk packed no records"
study "$TMP/g" chunk HOURS=1 > "$TMP/chunk2.log" 2>&1 || fail "the second chunk failed: $(tail -n 3 "$TMP/chunk2.log")"
grep -q "stopped after" "$TMP/chunk2.log" && fail "the second chunk stopped before the study was done"
grep -q "changed since its checkpoint" "$TMP/chunk2.log" && fail "the second chunk dropped a checkpoint"
/usr/bin/python3 - "$SRC/cache" "$TMP/g/ci/cache" <<'EOF2' || fail "a chunked run differs from the uninterrupted one"
import glob, os, sys, h5py
bad = []
for p in sorted(glob.glob(os.path.join(sys.argv[1], "shear-base-R3-*-base.h5"))):
    q = os.path.join(sys.argv[2], os.path.basename(p))
    a = dict(h5py.File(p, "r")["summary"].attrs)
    b = dict(h5py.File(q, "r")["summary"].attrs) if os.path.exists(q) else {}
    if any(k not in ("cpu_seconds", "wall_seconds") and str(a[k]) != str(b.get(k)) for k in a):
        bad.append(os.path.basename(p))
if bad:
    print("differ:", bad, file=sys.stderr)
    sys.exit(1)
EOF2

if [ $failures -gt 0 ]; then echo "records: $failures check(s) failed" >&2; exit 1; fi
echo "records: packed ($(du -sh "$R" | cut -f1)), reproducible; a checkpoint over the budget is left out and named; over the budget the shear records go lean, with the same fit table; the report from the records alone has the cache's fit table; restored into an empty folder the killed run resumes identical; edited options are not restored; adopt after a rebuild re-runs only what changed; chunks stop and resume identical"
