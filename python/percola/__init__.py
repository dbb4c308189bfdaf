"""percola's files as NumPy arrays (docs/model.md, "Stages and files").

    import percola
    run = percola.open_run("results/smoke/cache/shear-base-R3-gd0.1-base.h5")
    print(run.summary["v_p_star"], len(run.passes["band_time"]), run.particles["position"].shape)

open_run reads any stage output or checkpoint: its stage, its /summary attributes, its
pass records (shear), its velocity profiles (equilibrate), its particles and a shear run's
trajectory (run.trajectory: time, fine_position (frames x K x 3), fine_pass, and with
--trajectory-bed bed_position; empty without --trajectory-every), each as plain
Python values or NumPy arrays; a file of a newer format, of no percola stage or that cannot
be read raises percola.InputError with a one-line message. percola.h5 has the readers the
study report uses (load_study and the per-stage readers).
"""

from dataclasses import dataclass, field

import numpy as np

from . import h5
from .h5 import InputError, load_study

__all__ = ["InputError", "Run", "open_run", "load_study", "h5"]


@dataclass
class Run:
    path: str
    stage: str
    summary: dict = field(default_factory=dict)  # the /summary attributes
    config: dict = field(default_factory=dict)  # the options that made the file
    passes: dict = field(default_factory=dict)  # shear: one array per /passes dataset, one entry per pass
    profiles: dict = field(default_factory=dict)  # equilibrate: y, phi, vx, vx_affine
    particles: dict = field(default_factory=dict)  # position, velocity (N x 3), radius, kind; the box
    fines: dict = field(default_factory=dict)  # a tracer run's fines (/tracer): position, velocity, radius
    trajectory: dict = field(default_factory=dict)  # /trajectory's arrays, and its attributes every, frames, cut


def _group_arrays(f, name):
    if name not in f:
        return {}
    return {k: np.asarray(v[()]) for k, v in f[name].items() if hasattr(v, "shape")}


def open_run(path):
    """One percola HDF5 file (any stage, or a checkpoint) as a Run."""
    with h5.open_h5(path) as f:
        stage = h5.to_python(f.attrs.get("stage", ""))
        if not stage:
            raise InputError(f"{path}: no 'stage' attribute: not a percola file")
        version = h5.as_float(f.attrs.get("format_version"), 0)
        if version > h5.FORMAT_VERSION:
            raise InputError(f"{path}: format version {version:g} is newer than this reader's ({h5.FORMAT_VERSION})")
        summary = h5.attributes(f["summary"]) if "summary" in f else {}
        config = h5.parse_config(h5.to_python(f.attrs.get("config", "")))
        profiles = {k: h5.read_dataset(f, "profiles/" + k) for k in ("y", "phi", "vx", "vx_affine")}
        fines = {k: np.asarray(f["tracer/" + k][()]) for k in ("position", "velocity", "radius") if "tracer/" + k in f}
        trajectory = _group_arrays(f, "trajectory")
        if trajectory:
            trajectory.update({k: h5.to_python(f["trajectory"].attrs[k]) for k in ("every", "frames", "cut")})
        return Run(path, stage, summary, config, _group_arrays(f, "passes"),
                   {k: v for k, v in profiles.items() if v is not None}, h5.read_particles(f), fines, trajectory)
