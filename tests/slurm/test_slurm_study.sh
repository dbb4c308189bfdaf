#!/usr/bin/env bash
# The ci study on a real (throwaway, localhost) SLURM cluster:
#  (a) every stage ran as a SLURM job step (its output records SLURM_JOB_ID and step),
#  (b) at least two stages ran at the same time (make -j2 with srun steps),
#  (c) the summaries in the HDF5 outputs equal those of the local ci run bit for bit,
#  (d) a failing stage makes make fail with the stage's own message,
#  (e) the sbatch target's script finishes the study inside one allocation, continuing
#      from the cached outputs.
# Needs the local ci study in results/ci (the test command runs it first). Every wait has
# a time limit; what it starts it stops, by PID.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=/usr/bin/python3
work=$(mktemp -d /tmp/percola-slurm.XXXXXX)
chmod 0755 "$work"  # munged runs as the munge user and needs to reach its folder
source tests/slurm/cluster.sh
cleanup() { slurm_stop; rm -rf "$work"; }
trap cleanup EXIT
fail() { echo "slurm test FAILED: $*" >&2; exit 1; }

[ -s results/ci/report.md ] || fail "no local ci study in results/ci (run make -f Makefile.study STUDY=ci first)"
slurm_install
t0=$(date +%s)
slurm_start "$work/cluster"
echo "slurm test: one-node cluster up after $(( $(date +%s) - t0 )) s"

# The stages under srun, two at a time; a wrapper logs when each step starts and ends.
cat > "$work/timed-srun" <<'WRAP'
#!/usr/bin/env bash
log=$PERCOLA_STEP_LOG
echo "start $(date +%s.%N) $$" >> "$log"
srun -Q -n1 -c1 "$@"; rc=$?
echo "end $(date +%s.%N) $$" >> "$log"
exit $rc
WRAP
chmod +x "$work/timed-srun"
export PERCOLA_STEP_LOG="$work/steps.log"
t1=$(date +%s)
timeout 900 make --no-print-directory -f Makefile.study -j2 STUDY=ci RESULTS="$work/results" \
  THREADS=1 LAUNCH="$work/timed-srun" all > "$work/make.log" 2>&1 || { tail -20 "$work/make.log"; fail "the ci study under SLURM failed"; }
echo "slurm test: ci study under SLURM took $(( $(date +%s) - t1 )) s"

$PY - "$work/results/ci/cache" results/ci/cache "$PERCOLA_STEP_LOG" <<'CHECK'
import glob, os, sys
import h5py
slurm_dir, local_dir, step_log = sys.argv[1:4]
files = sorted(glob.glob(os.path.join(slurm_dir, "*.h5")))
assert files, "no outputs from the SLURM run"
# (a) every stage output was written inside a job step
for f in files:
    with h5py.File(f, "r") as h:
        job = h.attrs.get("slurm_job_id", b"")
        job = job.decode() if isinstance(job, bytes) else str(job)
        assert job, f"{f}: not written inside a SLURM job (no slurm_job_id)"
print(f"(a) {len(files)} stage outputs, each written inside a SLURM job step")
# (b) two steps overlapped in time
spans, open_ = [], {}
for line in open(step_log):
    kind, t, pid = line.split()
    if kind == "start": open_[pid] = float(t)
    else: spans.append((open_.pop(pid), float(t)))
spans.sort()
overlap = any(spans[i + 1][0] < max(e for _, e in spans[: i + 1]) for i in range(len(spans) - 1))
assert overlap, "no two stages ran at the same time"
print(f"(b) {len(spans)} job steps, at least two of them at the same time")
# (c) the summaries equal those of the local run, bit for bit (wall and CPU times and paths aside)
skip = ("wall", "cpu_seconds", "slurm", "source", "out", "message")
compared = 0
for f in files:
    g = os.path.join(local_dir, os.path.basename(f))
    assert os.path.exists(g), f"local run has no {os.path.basename(f)}"
    with h5py.File(f, "r") as a, h5py.File(g, "r") as b:
        if "summary" not in a: continue
        for k, v in a["summary"].attrs.items():
            if any(s in k.lower() for s in skip): continue
            w = b["summary"].attrs[k]
            same = (v == w) or (v != v and w != w)
            assert bool(same), f"{os.path.basename(f)}: summary {k} differs: {v!r} vs {w!r}"
            compared += 1
print(f"(c) {compared} summary values equal to the local run's, bit for bit")
CHECK

# (d) a failing stage fails make with the stage's message.
if timeout 300 make --no-print-directory -f Makefile.study STUDY=ci RESULTS="$work/bad" THREADS=1 \
     LAUNCH="srun -Q -n1 -c1" EQ_OPTS="--phi-min 0.9 --phi-max 0.95" all > "$work/bad.log" 2>&1; then
  fail "make succeeded although a stage was given a bad phi range"
fi
grep -q "percola-equilibrate: error:" "$work/bad.log" || { cat "$work/bad.log"; fail "make did not show the stage's message"; }
echo "(d) a failing stage stops make with: $(grep -m1 'percola-equilibrate: error:' "$work/bad.log")"

# (e) the sbatch script, inside one allocation, finishes a study whose last targets are gone.
rm -f "$work/results/ci/cache/fit.h5" "$work/results/ci/report.md"
make --no-print-directory -f Makefile.study sbatch STUDY=ci RESULTS="$work/results" TASKS=2 CPUS=1 TIME=00:10:00 > /dev/null
job=$(sbatch --parsable "$work/results/ci/study.sbatch")
t=0
while squeue -h -j "$job" 2>/dev/null | grep -q .; do
  sleep 1; t=$((t + 1)); [ $t -lt 600 ] || { scancel "$job"; fail "the sbatch job did not finish in 600 s"; }
done
[ -s "$work/results/ci/report.md" ] || { cat "$work/results/ci/logs/sbatch-$job.out" >&2; fail "the sbatch job did not produce the report"; }
echo "(e) sbatch job $job finished the study inside its allocation in ${t} s"
echo "slurm: 5 passed, 0 failed"
