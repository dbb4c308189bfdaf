"""Reading the percola stage outputs (docs/model.md, section Stages and files): the readers behind
percola.open_run and the study figures and report (scripts/figures.py, scripts/report.py).

Only the HDF5 files are read: the root attributes every stage writes (`stage`,
`format_version`, `percola_version`, `config`), the `/summary` attributes, and the few
datasets the figures need. Shear runs are grouped as percola-fit groups them (by R, and by
d, g and the bed-fine restitution where those vary), so that each group of points meets its
fitted curves in the fit file.

A path that does not exist is reported as missing (the caller decides what that means);
a file that exists but cannot be read, belongs to another stage or has a newer format
version raises InputError with a one-line message.
"""

import math
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

FORMAT_VERSION = 1  # the newest file format this reader knows (lib/io/provenance.hpp)
NAN = float("nan")


class InputError(Exception):
    """A real error in the inputs: the message is one line naming the file."""


# ---- attribute helpers ---------------------------------------------------------------------


def to_python(value):
    """An HDF5 attribute as a plain Python value (str, int, float, or a list)."""
    if isinstance(value, (bytes, np.bytes_)):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        if value.shape == ():
            return to_python(value[()])
        return [to_python(v) for v in value.tolist()]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def attributes(obj):
    return {k: to_python(v) for k, v in obj.attrs.items()}


def as_float(value, default=NAN):
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def is_finite(x):
    return isinstance(x, (int, float)) and math.isfinite(x)


def same_value(a, b):
    """percola-fit's comparison of parameters that came from one configuration value."""
    return abs(a - b) <= 1e-6 * max(abs(a), abs(b))


def number(v):
    """A number as C++ streams write it (6 significant digits): the fit stage's labels."""
    return "%g" % v


def parse_config(text):
    """The resolved configuration (CLI11 INI text: `key=value` lines, maybe `[section]`s)."""
    config = {}
    section = ""
    for raw in (text or "").splitlines():
        line = raw.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1].strip()
            continue
        if "=" not in line:
            continue
        key, value = (s.strip() for s in line.split("=", 1))
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "\"'":
            value = value[1:-1]
        config[(section + "." if section else "") + key] = value
    return config


# ---- files -----------------------------------------------------------------------------------


@dataclass
class StageFile:
    """What every stage output carries."""

    path: str
    stage: str
    format_version: int
    percola_version: str
    config_text: str
    config: dict
    summary: dict
    box: dict = field(default_factory=dict)  # /box attributes where the file is a checkpoint
    material: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)

    def get(self, name, default=NAN):
        return self.summary.get(name, default)

    def num(self, name):
        return as_float(self.summary.get(name, NAN))


def open_h5(path):
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    try:
        return h5py.File(path, "r")
    except OSError as e:
        reason = str(e).splitlines()[0] if str(e) else "not an HDF5 file"
        raise InputError(f"{path}: cannot be read as HDF5 ({reason})") from None


def read_stage_file(f, path, expected_stage):
    root = attributes(f)
    if "stage" not in root or "format_version" not in root:
        raise InputError(f"{path} is not a percola file (no stage/format_version attributes)")
    stage = str(root["stage"])
    version = int(as_float(root["format_version"], 0))
    if version > FORMAT_VERSION:
        raise InputError(
            f"{path} has format version {version}, newer than this script reads "
            f"({FORMAT_VERSION}); upgrade percola"
        )
    if expected_stage is not None and stage != expected_stage:
        raise InputError(f"{path} is a '{stage}'-stage output, given where a '{expected_stage}' one belongs")
    if "summary" not in f:
        raise InputError(f"{path}: no /summary group")
    config_text = str(root.get("config", ""))
    sf = StageFile(
        path=path,
        stage=stage,
        format_version=version,
        percola_version=str(root.get("percola_version", "unknown")),
        config_text=config_text,
        config=parse_config(config_text),
        summary=attributes(f["summary"]),
    )
    for name in ("box", "material", "params"):
        if name in f and isinstance(f[name], h5py.Group):
            setattr(sf, name, attributes(f[name]))
    return sf


def read_dataset(f, name):
    if name in f and isinstance(f[name], h5py.Dataset):
        return np.asarray(f[name][()], dtype=float).ravel()
    return None


# ---- shear runs ------------------------------------------------------------------------------


@dataclass
class ShearRun:
    file: StageFile
    trap_durations: object = None  # /trapping/duration (s) where present

    def __getattr__(self, name):
        # Summary attributes as fields: run.R, run.v_p_star, ...; NaN where absent.
        if name.startswith("__") or name in ("file", "trap_durations"):
            raise AttributeError(name)
        return self.file.num(name)

    @property
    def path(self):
        return self.file.path

    @property
    def coupling(self):
        return str(self.file.get("coupling", "unknown"))

    @property
    def n_passes(self):
        v = as_float(self.file.get("n_passes", NAN))
        return int(v) if math.isfinite(v) else -1

    @property
    def is_static(self):
        return self.file.num("gamma_dot") == 0.0

    @property
    def has_v_p(self):
        return is_finite(self.v_p_star) and self.n_passes != 0

    @property
    def velocity_scale(self):
        return math.sqrt(self.g * self.d)

    @property
    def v_rms_bed_scaled(self):
        v = self.file.num("v_rms_bed_star")
        if math.isfinite(v):
            return v
        return self.file.num("v_rms_bed") / self.velocity_scale

    @property
    def trap_time_scaled(self):
        """Trapping time in units of sqrt(d/g), with its standard error (NaN if unknown): the
        survival curve's tail time beyond the detector's cutoff (/summary:trap_time); files
        from before it was measured give the detector's mean (mean_trap_time)."""
        unit = math.sqrt(self.d / self.g)
        if "trap_time" in self.file.summary:
            return self.file.num("trap_time") / unit, self.file.num("trap_time_stderr") / unit
        t = self.mean_trap_time / unit
        err = NAN
        dur = self.trap_durations
        if dur is not None and len(dur) > 1:
            dur = dur[np.isfinite(dur)]
            if len(dur) > 1:
                err = float(np.std(dur, ddof=1) / math.sqrt(len(dur))) / unit
        return t, err

    @property
    def no_trapping_beyond_window(self):
        """True where the run found no trapping beyond the detector's window (free sifting)."""
        return str(self.file.summary.get("trapping", "")) == "none beyond the window"

    @property
    def key(self):
        return (self.R, self.d, self.g, self.restitution_bed_fine, self.fine_density)


def read_shear(path):
    with open_h5(path) as f:
        sf = read_stage_file(f, path, "shear")
        durations = read_dataset(f, "trapping/duration")
    for name in ("R", "d", "g", "gamma_dot", "gamma_dot_star"):
        if not math.isfinite(sf.num(name)):
            raise InputError(f"{path}: /summary:{name} is missing or not a finite number")
    return ShearRun(sf, durations)


@dataclass
class Group:
    """Shear runs that percola-fit fits together: the same R, d, g and bed-fine restitution."""

    key: tuple
    label: str = ""
    runs: list = field(default_factory=list)  # ascending gd*
    fit: object = None  # the matching FitGroup, if any

    @property
    def R(self):
        return self.key[0]

    @property
    def sheared(self):
        return [r for r in self.runs if not r.is_static]

    @property
    def static(self):
        return [r for r in self.runs if r.is_static]

    def display(self, unicode=True):
        """"R = 2" or "R = 2, d = 2.5 mm, g = 4.91 m/s², e = 0.2" (the varying parts only)."""
        parts = self.label.split(",")
        out = [f"R = {parts[0]}"]
        for p in parts[1:]:
            name, value = p.split("=", 1)
            v = float(value)
            if name == "d":
                out.append(f"d = {number(v * 1e3)} mm")
            elif name == "g":
                out.append(f"g = {number(v)} m/s²" if unicode else f"g = {number(v)} m/s^2")
            else:
                out.append(f"e = {number(v)}")
        return ", ".join(out)


def group_runs(runs):
    groups = []
    for run in runs:
        for g in groups:
            if all(same_value(a, b) or (a != a and b != b) for a, b in zip(g.key, run.key)):  # NaN: not recorded
                g.runs.append(run)
                break
        else:
            groups.append(Group(key=run.key, runs=[run]))
    groups.sort(key=lambda g: g.key)
    for g in groups:
        g.runs.sort(key=lambda r: r.gamma_dot_star)

    def varies(i):
        return any(not same_value(g.key[i], groups[0].key[i]) for g in groups)

    d_var, g_var, e_var, rho_var = varies(1), varies(2), varies(3), varies(4)
    for g in groups:
        label = number(g.key[0])
        if d_var:
            label += ",d=" + number(g.key[1])
        if g_var:
            label += ",g=" + number(g.key[2])
        if e_var:
            label += ",e=" + number(g.key[3])
        if rho_var:
            label += ",rho=" + number(g.key[4])
        g.label = label
    return groups


# ---- throats and equilibrate -----------------------------------------------------------------


@dataclass
class Throats:
    file: StageFile
    R: np.ndarray
    P_p: np.ndarray
    hist_edges: object = None
    hist_counts: object = None

    @property
    def path(self):
        return self.file.path

    @property
    def n_facets(self):
        return int(as_float(self.file.get("n_facets", 0), 0))

    @property
    def triangulation(self):
        return str(self.file.get("triangulation", "unknown"))

    @property
    def source(self):
        return str(self.file.get("source", ""))

    def at(self, R):
        """P_p at R, linear between the table's R values; None outside the table (no extrapolation)."""
        if len(self.R) == 0:
            return None
        slack = 1e-9 * abs(R)
        if R < self.R[0] - slack or R > self.R[-1] + slack:
            return None
        return float(np.interp(R, self.R, self.P_p))


def read_throats(path):
    with open_h5(path) as f:
        sf = read_stage_file(f, path, "throats")
        R = read_dataset(f, "P_p/R")
        P = read_dataset(f, "P_p/value")
        edges = read_dataset(f, "histogram/edges_over_d")
        counts = read_dataset(f, "histogram/counts")
    if R is None or P is None or len(R) != len(P):
        raise InputError(f"{path}: /P_p/R and /P_p/value are missing or differ in length")
    order = np.argsort(R)
    return Throats(sf, R[order], P[order], edges, counts)


@dataclass
class Bed:
    """An equilibrate-stage output: the sheared bed at its P0."""

    file: StageFile
    history: dict = field(default_factory=dict)
    profiles: dict = field(default_factory=dict)
    # The final state's particles (position and velocity N x 3, radius, kind) and the box
    # (Lx, Lz, y_bottom, y_top); empty where the file holds none.
    particles: dict = field(default_factory=dict)

    @property
    def path(self):
        return self.file.path


def read_particles(f):
    """/particles (position, velocity: N x 3; radius, kind) and the /box attributes, or {}."""
    if "particles/position" not in f or "particles/velocity" not in f or "particles/radius" not in f:
        return {}
    out = {"position": np.asarray(f["particles/position"][()], float).reshape(-1, 3),
           "velocity": np.asarray(f["particles/velocity"][()], float).reshape(-1, 3),
           "radius": np.asarray(f["particles/radius"][()], float).ravel(),
           "kind": np.asarray(f["particles/kind"][()]).ravel() if "particles/kind" in f else None}
    box = attributes(f["box"]) if "box" in f else {}
    out.update({k: as_float(box.get(k)) for k in ("Lx", "Lz", "y_bottom", "y_top")})
    return out


def read_equilibrate(path):
    with open_h5(path) as f:
        sf = read_stage_file(f, path, "equilibrate")
        history = {k: read_dataset(f, "history/" + k) for k in ("time", "h", "phi", "P0")}
        profiles = {k: read_dataset(f, "profiles/" + k) for k in ("y", "phi", "vx", "vx_affine")}
        particles = read_particles(f)
    return Bed(sf, {k: v for k, v in history.items() if v is not None},
               {k: v for k, v in profiles.items() if v is not None}, particles)


# ---- fit -------------------------------------------------------------------------------------


@dataclass
class Node:
    """One HDF5 group of the fit file: its attributes, datasets and subgroups."""

    attrs: dict = field(default_factory=dict)
    data: dict = field(default_factory=dict)
    groups: dict = field(default_factory=dict)

    def sub(self, name):
        return self.groups.get(name, Node())

    def fitted(self):
        return self.attrs.get("status") == "fitted"

    def reason(self):
        r = str(self.attrs.get("reason", "") or "")
        return r if r else "no reason recorded"

    def param(self, name):
        """(value, stderr, stderr_scaled) or None where the parameter is not stored."""
        if name not in self.attrs:
            return None
        return (
            as_float(self.attrs[name]),
            as_float(self.attrs.get(name + "_stderr", NAN)),
            as_float(self.attrs.get(name + "_stderr_scaled", NAN)),
        )


def read_node(h5group):
    node = Node(attrs=attributes(h5group))
    for name, obj in h5group.items():
        if isinstance(obj, h5py.Group):
            node.groups[name] = read_node(obj)
        elif isinstance(obj, h5py.Dataset):
            value = obj[()]
            node.data[name] = np.asarray(value, dtype=float).ravel() if np.asarray(value).dtype.kind in "fiub" else to_python(value)
    return node


@dataclass
class FitGroup:
    key: tuple
    label: str
    node: Node

    @property
    def passing_probability(self):
        v = self.node.attrs.get("P_p")
        return None if v is None else as_float(v)

    @property
    def free_sifting(self):
        return self.passing_probability == 1.0


@dataclass
class Fit:
    file: StageFile
    root: Node
    groups: list

    @property
    def path(self):
        return self.file.path

    def group_for(self, key):
        # A fit file from before the fine density was part of the key has NaN there: any.
        for g in self.groups:
            if all(same_value(a, b) or (i == 4 and not is_finite(a)) for i, (a, b) in enumerate(zip(g.key, key))):
                return g
        return None


def read_fit(path):
    with open_h5(path) as f:
        sf = read_stage_file(f, path, "fit")
        root = read_node(f)
    groups = []
    for name, node in root.sub("groups").groups.items():
        a = node.attrs
        key = tuple(as_float(a.get(k)) for k in ("R", "d", "g", "restitution_bed_fine", "fine_density"))
        groups.append(FitGroup(key=key, label=str(a.get("label", name[2:])), node=node))
    groups.sort(key=lambda g: g.key)
    return Fit(sf, root, groups)


# ---- the whole study -------------------------------------------------------------------------


@dataclass
class Study:
    name: str
    directory: str
    runs: list = field(default_factory=list)
    groups: list = field(default_factory=list)
    throats: list = field(default_factory=list)
    beds: list = field(default_factory=list)
    fit: object = None
    fit_path: str = ""
    preset_path: str = ""
    preset_text: str = ""
    missing: list = field(default_factory=list)  # (role, path) of named files that do not exist

    def bed_for(self, path):
        """The equilibrate output a throats file's `source` names, if it is among the inputs."""
        if not path:
            return None
        target = os.path.normpath(path)
        for b in self.beds:
            if os.path.normpath(b.path) == target or os.path.basename(b.path) == os.path.basename(target):
                return b
        return None

    def first_with(self, attribute):
        """The first input file (beds first, then shear runs) with a non-empty /box, /material or /params."""
        for sf in [b.file for b in self.beds] + [r.file for r in self.runs]:
            if getattr(sf, attribute):
                return sf
        return None


def load_study(name, directory, shear, throats, equilibrate, fit_path=None, preset=None):
    """Reads every named file; missing ones are recorded, unreadable ones raise InputError."""
    study = Study(name=name, directory=directory, fit_path=fit_path or "")

    def present(role, path):
        if os.path.exists(path):
            return True
        study.missing.append((role, path))
        return False

    def read(reader, path):
        try:
            return reader(path)
        except InputError:
            raise
        except (OSError, KeyError, ValueError, TypeError) as e:  # a damaged file: name it, in one line
            reason = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise InputError(f"{path}: cannot be read ({reason})") from None

    study.runs = [read(read_shear, p) for p in shear if present("shear", p)]
    study.throats = [read(read_throats, p) for p in throats if present("throats", p)]
    study.beds = [read(read_equilibrate, p) for p in equilibrate if present("equilibrate", p)]
    if fit_path and present("fit", fit_path):
        study.fit = read(read_fit, fit_path)
    if preset:
        study.preset_path = preset
        if present("preset", preset):
            try:
                with open(preset, encoding="utf-8", errors="replace") as f:
                    study.preset_text = f.read()
            except OSError as e:
                raise InputError(f"{preset}: cannot be read ({e.strerror})") from None
    if not study.runs:
        named = len(shear)
        if named == 0:
            raise InputError("no shear-stage file given (--shear)")
        raise InputError(f"none of the {named} shear-stage file(s) given exists")
    study.groups = group_runs(study.runs)
    if study.fit is not None:
        for g in study.groups:
            g.fit = study.fit.group_for(g.key)
    return study
