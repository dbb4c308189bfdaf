"""The cost model's counts against a finished study's runs (issue: the plan's predicted bed
steps and fine sub-steps for the ci study within 10 % of the counts the runs report).

    python3 tests/scripts/check_plan_counts.py STUDY [RESULTS]

The plan is made a priori (scripts/plan.py --a-priori: from the options alone, as for a study
not yet run, no file read) from the recipe lines of `make -n -B`; every shear run's
predicted bed steps and fine sub-steps must be within 10 % of its summary's n_bed_steps and
n_fine_steps. Steps are counted, not timed. Exits 1 on any miss.
"""

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import plan  # noqa: E402

TOLERANCE = 0.10


def main():
    study = sys.argv[1] if len(sys.argv) > 1 else "ci"
    results = sys.argv[2] if len(sys.argv) > 2 else "results"
    text = subprocess.run(["make", "--no-print-directory", "-f", "Makefile.study", "-n", "-B", "-k", f"STUDY={study}",
                           f"RESULTS={results}", "all"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                          text=True).stdout
    runs = plan.parse_commands(text)
    rows = plan.plan(runs, plan.Context(runs, a_priori=True), None)
    checked, misses = 0, []
    for r in rows:
        if r["stage"] != "shear":
            continue
        path = os.path.join(ROOT, r["out"] + ".json")
        with open(path) as f:
            s = json.loads(f.read().strip().splitlines()[-1])
        for key, measured in (("bed_steps", s["n_bed_steps"]), ("fine_steps", s["n_fine_steps"])):
            ratio = r[key] / measured if measured else float("inf")
            checked += 1
            line = f"{os.path.basename(r['out'])}: {key} predicted {r[key]:.4g}, counted {measured}, ratio {ratio:.3f}"
            if abs(ratio - 1) > TOLERANCE:
                misses.append(line)
    for m in misses:
        print("plan: miss: " + m, file=sys.stderr)
    if checked == 0:
        print("plan: no shear run to check", file=sys.stderr)
        sys.exit(1)
    print(f"{study} study: the plan's bed steps and fine sub-steps are within {TOLERANCE:.0%} of the runs' counts in "
          f"{checked - len(misses)} of {checked}")
    sys.exit(1 if misses else 0)


if __name__ == "__main__":
    main()
