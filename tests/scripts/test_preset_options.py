"""Every preset's stage commands name only options their stage knows: for each pipelines/*.mk,
the recipe lines of `make -n -B` (every run's command) are parsed, and each option must be
one that `percola-<stage> --help` lists, so that a misspelt option in a preset fails here and
not hours into a study."""

import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_harness import BIN, REPO  # noqa: E402

sys.path.insert(0, os.path.join(REPO, "scripts"))
import plan  # noqa: E402


def known_options(stage):
    out = subprocess.run([os.path.join(BIN, f"percola-{stage}"), "--help"], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True).stdout
    return set(re.findall(r"(?m)^\s+--([a-zA-Z][\w-]*)", out)) | set(re.findall(r",\s*--([a-zA-Z][\w-]*)", out))


def main():
    presets = sorted(f[:-3] for f in os.listdir(os.path.join(REPO, "pipelines")) if f.endswith(".mk"))
    known = {s: known_options(s) for s in ("prepare", "equilibrate", "shear", "throats", "fit")}
    problems, checked = [], 0
    scratch = tempfile.TemporaryDirectory(prefix="percola_presets_")  # the option stamps make writes as it reads a preset
    for p in presets:
        text = subprocess.run(["make", "--no-print-directory", "-f", "Makefile.study", "-n", "-B", "-k", f"STUDY={p}",
                               f"RESULTS={scratch.name}", "all"], cwd=REPO, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True).stdout
        runs = plan.parse_commands(text)
        if not runs and p != "hard":
            problems.append(f"{p}: no stage command found in `make -n -B`")
        for stage, opts, out in runs:
            checked += 1
            for name in opts:
                if name not in known[stage]:
                    problems.append(f"{p}: {os.path.basename(out)}: percola-{stage} has no option --{name}")
    scratch.cleanup()
    for line in sorted(set(problems)):
        print("FAIL " + line)
    print(f"{checked} stage commands of {len(presets)} presets checked; {len(set(problems))} unknown option(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
