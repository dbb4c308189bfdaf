"""A study's compact per-run records, and the way back into its cache (docs/model.md,
"Records").

    make -f Makefile.study records STUDY=name          pack: cache -> results/<name>/records
    make -f Makefile.study records-report STUDY=name   report, figures and fit tables from records
    make -f Makefile.study restore STUDY=name          records -> cache, then `make` goes on

The cache (results/<name>/cache) is not committed: its files hold whole states and a long
study's cache runs to hundreds of MB. A record keeps what the report and later analysis read,
gzip-compressed:
- a shear run: every group but the state (/particles, /contacts, /neighbour, /tracer (the
  fines), /drift/sums) and the list of every trapping event (/trapping/all; the durations
  /trapping/duration stay, in single precision); its time series (/samples, /depth) thinned
  to at most 500 rows (attribute `stride` on the group), in single precision, and the
  per-pass table /passes in single precision. Where the finished runs' records would not fit
  in --max-mb, every shear record also leaves out /passes and /trapping/duration (the report,
  figures and fits read neither; the manifest says `lean`);
- an equilibrate run: /summary, /history, /profiles and the final positions, velocities,
  radii and kinds, in single precision, of the particles that cut the plane z = Lz/2 (those
  the report's bed pictures draw), not the state to shear from;
- a throats run: everything but the per-facet /constrictions (/P_p and the histogram stay);
- an unfinished run (a checkpoint with no output yet): the whole checkpoint, so that the run
  goes on where it stopped, on this machine or another; the most CPU invested first, while
  they fit in --max-mb (a stale one, whose options changed since, is left out too).
Each record's root attribute `record` says what was left out. records/options holds the
option stamps the runs were made with.

`restore` puts the shear and throats records into the cache as finished targets and the
checkpoints back beside their targets, after the Makefile has made the beds those runs start
from (prepare and equilibrate are deterministic, so the remade beds equal the recorded runs'
inputs; a resumed stage checks its input's data hash). A record whose option stamps differ
from the study's present ones is left out, so that make runs it afresh. A restored target is
newer than its inputs and the executables, so make takes it as done; editing the engine's
sources afterwards rebuilds the executables and makes every target stale, as ever.
"""

import argparse
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time

import h5py
import numpy as np

PROG = "records.py"
MAX_ROWS = 500
MAX_DATASET_BYTES = 256 * 1024  # any other dataset larger than this is left out (and named)
STATE_GROUPS = ("particles", "contacts", "neighbour", "drift/sums", "tracer", "trapping/all")
LEAN_GROUPS = ("passes", "trapping/duration")  # also left out of a lean record
SERIES_GROUPS = ("samples", "depth")
BED_FIELDS = ("particles/position", "particles/velocity", "particles/radius", "particles/kind")
THROAT_STATE = ("constrictions",)
# The Makefile's target names (Makefile.study, "the study"): bed and shear-rate names never
# hold "-R", a variant's name holds no "-".
SHEAR_RE = re.compile(r"^shear-(?P<bed>.+?)-R(?P<R>[0-9.]+)-(?:gd(?P<g>[^-]+)|(?P<static>static))-(?P<v>[^-]+)\.h5$")
THROATS_RE = re.compile(r"^throats-(?P<bed>.+)-gd(?P<g>[^-]+)\.h5$")
EQ_RE = re.compile(r"^eq-(?P<bed>.+)-gd(?P<g>[^-]+)\.h5$")


class RecordsError(Exception):
    pass


def under(name, groups):
    return any(name == g or name.startswith(g + "/") for g in groups)


def copy_attrs(src, dst):
    for k, v in src.attrs.items():
        dst.attrs[k] = v


def write_dataset(dst, name, data, attrs):
    data = np.asarray(data)
    kw = {"track_times": False}
    if data.nbytes > 4096 and data.dtype.kind in "fiub":
        kw.update(compression="gzip", compression_opts=6, shuffle=True)
    d = dst.create_dataset(name, data=data, **kw)
    for k, v in attrs.items():
        d.attrs[k] = v


def new_file(path):
    """An HDF5 file whose objects carry no time stamps, so that the same content packs to the
    same bytes (records are committed)."""
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    fcpl.set_obj_track_times(False)
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
    return h5py.File(h5py.h5f.create(path.encode(), h5py.h5f.ACC_TRUNC, fcpl=fcpl, fapl=fapl))


def new_group(dst, name, src_group):
    parent, _, leaf = name.rpartition("/")
    base = dst[parent] if parent else dst
    if leaf not in base:
        gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
        gcpl.set_obj_track_times(False)
        h5py.h5g.create(base.id, leaf.encode(), gcpl=gcpl)
    g = dst[name]
    copy_attrs(src_group, g)
    return g


def mid_plane_rows(src):
    """The particles whose sphere cuts the plane z = Lz/2: those the bed figure draws
    (scripts/figures.py, fig6), about a twentieth of the bed."""
    z = src["particles/position"][()][:, 2]
    r = src["particles/radius"][()]
    Lz = float(src["box"].attrs["Lz"])
    dz = z - 0.5 * Lz
    dz -= Lz * np.round(dz / Lz)
    return np.abs(dz) < r


def compact(src_path, dst_path, stage, lean=False):
    """Writes the record of one finished stage output; returns what was left out. A lean
    shear record leaves out LEAN_GROUPS too."""
    dropped, thinned = [], []
    state_groups = STATE_GROUPS + (LEAN_GROUPS if lean else ())
    with h5py.File(src_path, "r") as src, new_file(dst_path) as dst:
        copy_attrs(src, dst)
        series_rows = {}

        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                if stage == "shear" and under(name, state_groups):
                    return
                if stage == "throats" and under(name, THROAT_STATE):
                    return
                new_group(dst, name, obj)
                return
            if stage == "shear":
                if under(name, state_groups):
                    dropped.append(name)
                    return
                if name == "trapping/duration" and obj.dtype.kind == "f":
                    write_dataset(dst, name, obj[()].astype(np.float32), obj.attrs)
                    return
                top = name.split("/")[0]
                if top in SERIES_GROUPS and obj.ndim >= 1 and obj.shape[0] > MAX_ROWS:
                    stride = math.ceil(obj.shape[0] / MAX_ROWS)
                    series_rows[top] = stride
                    rows = obj[::stride]
                    write_dataset(dst, name, rows.astype(np.float32) if rows.dtype.kind == "f" else rows, obj.attrs)
                    thinned.append(name)
                    return
                if top == "passes" and obj.dtype.kind == "f":
                    write_dataset(dst, name, obj[()].astype(np.float32), obj.attrs)
                    return
            elif stage == "equilibrate":
                if under(name, ("particles", "contacts", "neighbour", "control")):
                    if name not in BED_FIELDS:
                        dropped.append(name)
                        return
                    data = obj[()][mid_plane_rows(src)]
                    if data.dtype.kind == "f":
                        data = data.astype(np.float32)
                    write_dataset(dst, name, data, obj.attrs)
                    return
            elif stage == "throats" and under(name, THROAT_STATE):
                dropped.append(name)
                return
            if obj.nbytes > MAX_DATASET_BYTES:
                dropped.append(name)
                return
            write_dataset(dst, name, obj[()], obj.attrs)

        src.visititems(visit)
        for top, stride in series_rows.items():
            dst[top].attrs["stride"] = stride
        note = "compact record of " + os.path.basename(src_path)
        if stage == "equilibrate":
            note += ("; left out: the state (/contacts, /neighbour, /control and /particles but for position, "
                     "velocity, radius and kind of the particles that cut the plane z = Lz/2, kept in single "
                     "precision): not a bed to shear from")
            dropped = [n for n in dropped if not under(n, ("particles", "contacts", "neighbour", "control"))]
        if dropped:
            state = state_groups if stage == "shear" else THROAT_STATE
            groups = sorted({next((g for g in state if under(n, (g,))), n) for n in dropped})
            note += "; left out: " + ", ".join("/" + g for g in groups)
        if thinned:
            note += f"; time series thinned to at most {MAX_ROWS} rows (attribute stride), in single precision"
        if stage == "shear" and "passes" in dst:
            note += "; /passes in single precision"
        if stage == "shear" and "trapping/duration" in dst:
            note += "; /trapping/duration in single precision"
        dst.attrs["record"] = note
    return dropped, thinned


def repack(src_path, dst_path):
    """A whole file, every dataset gzip-compressed (a checkpoint; HDF5 reads it as before)."""
    with h5py.File(src_path, "r") as src, new_file(dst_path) as dst:
        copy_attrs(src, dst)

        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                new_group(dst, name, obj)
            else:
                write_dataset(dst, name, obj[()], obj.attrs)

        src.visititems(visit)


def stage_of(path):
    try:
        with h5py.File(path, "r") as f:
            stage = f.attrs.get("stage", b"")
            return stage.decode() if isinstance(stage, bytes) else str(stage)
    except OSError:
        return ""


def finished_outputs(cache):
    """The stage outputs make has finished: OUT.h5 beside its JSON line OUT.h5.json. A make
    stopped between a stage's end and that line leaves it in OUT.h5.json.tmp: it is moved
    into place here."""
    out = []
    for name in sorted(os.listdir(cache)):
        path = os.path.join(cache, name)
        if not name.endswith(".h5") or name.endswith(".ckpt.h5"):
            continue
        if not os.path.isfile(path + ".json") and os.path.isfile(path + ".json.tmp") and stage_of(path):
            with open(path + ".json.tmp") as f:
                lines = [line for line in f.read().splitlines() if line.strip()]
            if lines:
                with open(path + ".json.new", "w") as f:
                    f.write(lines[-1] + "\n")
                os.replace(path + ".json.new", path + ".json")
                os.remove(path + ".json.tmp")
        if os.path.isfile(path + ".json"):
            out.append(name)
    return out


def in_flight(cache):
    """Checkpoints whose target does not exist yet (a run that was stopped)."""
    out = []
    for name in sorted(os.listdir(cache)):
        if name.endswith(".h5.ckpt.h5"):
            target = name[: -len(".ckpt.h5")]
            if not os.path.exists(os.path.join(cache, target)):
                out.append(target)
    return out


def stale_output(cache, name):
    """True when an option stamp of the output (its own or its inputs') is newer than it."""
    stamps = stamps_of(name)
    t = os.path.getmtime(os.path.join(cache, name))
    return bool(stamps) and any(os.path.isfile(os.path.join(cache, "options", s)) and
                                os.path.getmtime(os.path.join(cache, "options", s)) > t for s in stamps)


def stale_checkpoint(cache, target):
    """True when an option stamp of the target is newer than its checkpoint (Makefile.study then
    removes the checkpoint and starts the run afresh)."""
    stamps = stamps_of(target)
    t = os.path.getmtime(os.path.join(cache, target + ".ckpt.h5"))
    return bool(stamps) and any(os.path.isfile(os.path.join(cache, "options", s)) and
                                os.path.getmtime(os.path.join(cache, "options", s)) > t for s in stamps)


def invested(ckpt):
    """CPU seconds a checkpoint holds (a shear run's own count; 0 where it has none)."""
    try:
        with h5py.File(ckpt, "r") as f:
            if "shear_state" in f and "cpu_seconds" in f["shear_state"].attrs:
                return float(f["shear_state"].attrs["cpu_seconds"])
    except OSError:
        pass
    return 0.0


def dir_size(path):
    total = 0
    for root, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
    return total


def pack(cache, records, max_mb):
    if not os.path.isdir(cache):
        raise RecordsError(f"{cache}: no such folder (run the study first)")
    parent = os.path.dirname(os.path.abspath(records))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".records.", dir=parent)
    os.chmod(tmp, 0o755)  # a folder like any other (mkdtemp makes it private)
    try:
        manifest = {"records": [], "in_flight": []}
        manifest["stale_left_out"] = []
        manifest["lean"] = False

        def pack_finished(lean):
            manifest["records"], manifest["stale_left_out"] = [], []
            for name in finished_outputs(cache):
                src = os.path.join(cache, name)
                stage = stage_of(src)
                if stage not in ("shear", "equilibrate", "throats"):
                    continue
                if stale_output(cache, name):  # made with options since changed: make runs it again
                    manifest["stale_left_out"].append(name)
                    continue
                compact(src, os.path.join(tmp, name), stage, lean)
                shutil.copyfile(src + ".json", os.path.join(tmp, name + ".json"))
                manifest["records"].append({"file": name, "stage": stage, "output_bytes": os.path.getsize(src),
                                            "record_bytes": os.path.getsize(os.path.join(tmp, name))})

        pack_finished(False)
        stamps = os.path.join(cache, "options")
        if os.path.isdir(stamps):
            shutil.copytree(stamps, os.path.join(tmp, "options"),
                            ignore=lambda d, names: [n for n in names if re.search(r"\.new(\.[0-9]+)?$", n)])
        if dir_size(tmp) > max_mb * 1e6:
            # Too many runs for whole records: every shear record without its per-pass table and
            # trapping durations, which nothing made from the records reads.
            full = dir_size(tmp)
            pack_finished(True)
            manifest["lean"] = True
            print(f"{PROG}: the finished runs' records would take {full / 1e6:.1f} MB, more than --max-mb "
                  f"{max_mb:g}: the shear records leave out {', '.join('/' + g for g in LEAN_GROUPS)} "
                  f"({dir_size(tmp) / 1e6:.1f} MB)", file=sys.stderr)
        if dir_size(tmp) > max_mb * 1e6:
            raise RecordsError(f"the finished runs' records alone would take {dir_size(tmp) / 1e6:.1f} MB "
                               f"even without {', '.join('/' + g for g in LEAN_GROUPS)}, more than --max-mb {max_mb:g}")
        # The checkpoints, the most CPU invested first, while they fit: one left out only costs
        # its rerun, and the manifest names it.
        manifest["in_flight_left_out"] = []
        targets = sorted(in_flight(cache), key=lambda t: (-invested(os.path.join(cache, t + ".ckpt.h5")), t))
        if targets:
            os.makedirs(os.path.join(tmp, "in-flight"))
        for target in targets:
            ckpt = os.path.join(cache, target + ".ckpt.h5")
            if stale_checkpoint(cache, target):
                manifest["in_flight_left_out"].append({"target": target, "cpu_seconds": invested(ckpt),
                                                       "why": "its options changed since it was written: make starts it afresh"})
                continue
            dst = os.path.join(tmp, "in-flight", target + ".ckpt.h5")
            repack(ckpt, dst)
            traj = os.path.join(cache, target + ".ckpt.trajectory")
            if os.path.isfile(traj):
                shutil.copyfile(traj, dst[: -len(".h5")] + ".trajectory")
            if dir_size(tmp) > max_mb * 1e6:
                for f in (dst, dst[: -len(".h5")] + ".trajectory"):
                    if os.path.exists(f):
                        os.remove(f)
                manifest["in_flight_left_out"].append({"target": target, "cpu_seconds": invested(ckpt),
                                                       "why": f"over --max-mb {max_mb:g}: it runs again from the start"})
                continue
            manifest["in_flight"].append({"target": target, "checkpoint_bytes": os.path.getsize(ckpt)})
        total = dir_size(tmp)
        manifest["total_bytes"] = total
        with open(os.path.join(tmp, "MANIFEST.json"), "w") as f:
            json.dump(manifest, f, indent=1, sort_keys=True)
            f.write("\n")
        if total > max_mb * 1e6:
            raise RecordsError(f"the records would take {total / 1e6:.1f} MB, more than --max-mb {max_mb:g}")
        if os.path.isdir(records):
            old = records + ".old"
            shutil.rmtree(old, ignore_errors=True)
            os.rename(records, old)
            os.rename(tmp, records)
            shutil.rmtree(old)
        else:
            os.rename(tmp, records)
        tmp = None
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    n_done = len(manifest["records"])
    print(f"{PROG}: {n_done} finished run(s) and {len(manifest['in_flight'])} checkpoint(s) in {records}: "
          f"{total / 1e6:.2f} MB", file=sys.stderr)
    for name in manifest["stale_left_out"]:
        print(f"{PROG}: {name} is left out: its options changed since it was made (make runs it again)", file=sys.stderr)
    for left in manifest["in_flight_left_out"]:
        print(f"{PROG}: the checkpoint of {left['target']} ({left['cpu_seconds']:.0f} CPU s) is left out: {left['why']}",
              file=sys.stderr)


def stamps_of(name):
    """The option stamps (Makefile.study) a target depends on: its own and, through its
    inputs, theirs."""
    own = own_stamps(name)
    if own is None:
        return None
    parent = parent_of(name)
    return own + (stamps_of(parent) or [] if parent else [])


def input_of(name):
    """The bed file a shear or throats target starts from."""
    m = SHEAR_RE.match(name)
    if m:
        return f"bed-{m['bed']}.h5" if m["static"] else f"eq-{m['bed']}-gd{m['g']}.h5"
    m = THROATS_RE.match(name)
    if m:
        return f"eq-{m['bed']}-gd{m['g']}.h5"
    return None


BED_RE = re.compile(r"^bed-(?P<bed>.+)\.h5$")


def own_stamps(name):
    """The option stamps a target's own rule names (its inputs' stamps are its inputs')."""
    m = BED_RE.match(name)
    if m:
        return [f"prepare-{m['bed']}"]
    m = EQ_RE.match(name)
    if m:
        return [f"equilibrate-{m['bed']}"]
    m = SHEAR_RE.match(name)
    if m:
        return [f"shear-{m['v']}-R{m['R']}", f"shear-R{m['R']}-gd{'static' if m['static'] else m['g']}"]
    m = THROATS_RE.match(name)
    return ["throats"] if m else None


def parent_of(name):
    m = EQ_RE.match(name)
    if m:
        return f"bed-{m['bed']}.h5"
    return input_of(name)


def adoptable(cache):
    """The finished bed, equilibrate, shear and throats outputs that no option stamp is newer
    than, and whose input is itself adoptable: what `make adopt` takes as up to date; then the
    checkpoints of unfinished runs on those inputs (OUT.ckpt.h5), to be touched after them."""
    names = [n for n in finished_outputs(cache) if own_stamps(n) is not None]
    ok = {}

    def good(name):
        if name in ok:
            return ok[name]
        ok[name] = False
        path = os.path.join(cache, name)
        if not os.path.isfile(path) or not os.path.isfile(path + ".json"):
            return False
        t = os.path.getmtime(path)
        for s in own_stamps(name):
            stamp = os.path.join(cache, "options", s)
            if not os.path.isfile(stamp) or os.path.getmtime(stamp) > t:
                return False
        parent = parent_of(name)
        ok[name] = parent is None or good(parent)
        return ok[name]

    out = [n for n in names if good(n)]
    # Checkpoints of unfinished runs that were current (no stamp newer) and start from an
    # adopted input: touched after it, so that make does not take them as stale. A run being
    # made again (its options changed) has an older output beside its checkpoint: its
    # checkpoint counts too.
    checkpoints = sorted(n[: -len(".ckpt.h5")] for n in os.listdir(cache) if n.endswith(".h5.ckpt.h5"))
    for target in checkpoints:
        ckpt = os.path.join(cache, target + ".ckpt.h5")
        stamps = own_stamps(target)
        if stamps is None:
            continue
        t = os.path.getmtime(ckpt)
        if all(os.path.isfile(os.path.join(cache, "options", s)) and os.path.getmtime(os.path.join(cache, "options", s)) <= t
               for s in stamps) and (parent_of(target) is None or good(parent_of(target))):
            out.append(target + ".ckpt.h5")
    return out


def restorable(records, cache):
    """(finished targets, checkpoint targets, [(target, reason left out)])."""
    manifest_path = os.path.join(records, "MANIFEST.json")
    if not os.path.isfile(manifest_path):
        raise RecordsError(f"{records}: no MANIFEST.json (not a records folder; make ... records writes one)")
    with open(manifest_path) as f:
        manifest = json.load(f)
    finished, ckpts, skipped = [], [], []
    candidates = [(r["file"], False) for r in manifest["records"] if r["stage"] in ("shear", "throats")]
    candidates += [(r["target"], True) for r in manifest["in_flight"]]
    for name, is_ckpt in candidates:
        stamps = stamps_of(name)
        if stamps is None:
            skipped.append((name, "not a target name of Makefile.study"))
            continue
        why = None
        for s in stamps:
            then = os.path.join(records, "options", s)
            now = os.path.join(cache, "options", s)
            if not os.path.isfile(then):
                why = f"its option stamp {s} was not recorded"
            elif not os.path.isfile(now):
                why = f"the study has no option stamp {s} now"
            elif open(then).read() != open(now).read():
                why = f"its options ({s}) differ from the study's now"
            if why:
                break
        if why:
            skipped.append((name, why))
        elif os.path.exists(os.path.join(cache, name)):
            skipped.append((name, "the cache has it already"))
        else:
            (ckpts if is_ckpt else finished).append(name)
    return finished, ckpts, skipped


def restore(records, cache, inputs_only):
    finished, ckpts, skipped = restorable(records, cache)
    if inputs_only:
        for name in sorted({input_of(n) for n in finished + ckpts}):
            print(os.path.join(cache, name))
        return
    for name, why in skipped:
        print(f"{PROG}: {name} not restored: {why}", file=sys.stderr)
    missing = sorted({input_of(n) for n in finished + ckpts if not os.path.isfile(os.path.join(cache, input_of(n)))})
    if missing:
        raise RecordsError("make the restored runs' inputs first (make -f Makefile.study restore does): " + " ".join(missing))
    newest_input = max([os.path.getmtime(os.path.join(cache, input_of(n))) for n in finished + ckpts] or [0])
    # The restored files are newer than their inputs, their stamps and the executables.
    stamp_time = max([newest_input] + [os.path.getmtime(os.path.join(cache, "options", s))
                                       for n in finished + ckpts for s in stamps_of(n)])
    # ... and than the executables the Makefile touched before (now, at the earliest).
    t = max(stamp_time + 0.01, time.time())
    for name in finished:
        for suffix in (".json", ""):
            dst = os.path.join(cache, name + suffix)
            shutil.copyfile(os.path.join(records, name + suffix), dst + ".restore")
            os.replace(dst + ".restore", dst)
            os.utime(dst, (t, t))
    for name in ckpts:
        for suffix in (".ckpt.h5", ".ckpt.trajectory"):
            src = os.path.join(records, "in-flight", name + suffix)
            if not os.path.isfile(src):
                continue
            dst = os.path.join(cache, name + suffix)
            shutil.copyfile(src, dst + ".restore")
            os.replace(dst + ".restore", dst)
            os.utime(dst, (t, t))
    print(f"{PROG}: restored {len(finished)} finished run(s) and {len(ckpts)} checkpoint(s) into {cache}"
          + (f"; {len(skipped)} left out" if skipped else ""), file=sys.stderr)


def main(argv=None):
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    a = sub.add_parser("pack", help="write the records of a study's cache (replacing the folder's)")
    a.add_argument("--cache", required=True)
    a.add_argument("--records", required=True)
    a.add_argument("--max-mb", type=float, default=20.0, help="refuse to write more than this (default 20)")
    b = sub.add_parser("restore", help="put finished runs and checkpoints back into a cache")
    b.add_argument("--records", required=True)
    b.add_argument("--cache", required=True)
    b.add_argument("--inputs", action="store_true", help="only print the bed files the restored runs start from")
    c = sub.add_parser("adoptable", help="print the finished outputs that `make adopt` may take as up to date")
    c.add_argument("--cache", required=True)
    args = p.parse_args(argv)
    try:
        if args.command == "pack":
            pack(args.cache, args.records, args.max_mb)
        elif args.command == "adoptable":
            for name in adoptable(args.cache):
                print(os.path.join(args.cache, name))
        else:
            restore(args.records, args.cache, args.inputs)
    except (RecordsError, OSError) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
