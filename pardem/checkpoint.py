"""Checkpoints: the full state of a run, written atomically, verified on load, and the resume rules.

A checkpoint (``DIR/checkpoint.h5``, the previous generation in ``DIR/checkpoint.prev.h5``; layout in
``docs/output.md``) holds everything the next step depends on:

- every :class:`~pardem.state.ParticleState` field of all particles, gathered on the root and sorted by gid (the
  spatial sort code included, and the grid of the last reorder, so the storage and pair order continue);
- the ball-ball contact history as a gid-pair keyed table (keys ``min << 32 | max``, values (m, 6)): it does not
  depend on the rank count, so a run can continue on another number of ranks;
- the walls (geometry, a mesh wall's pose included, velocity, contact rows), the clock (time, step), the timestep and whether the automatic
  step is due for re-evaluation, the random generator's state, the scenario's schedule, the resolved scenario
  and the runner's place in the snapshot series.

Forces depend only on the contacting pairs, summed in gid-pair order, and the automatic step is re-evaluated at
fixed step numbers, so a run continued from a checkpoint on the same rank count is bit-identical to the
uninterrupted run (tests/test_restart.py).

Writing: root only, to ``checkpoint.h5.tmp``, fsync, then ``checkpoint.h5 -> checkpoint.prev.h5`` and
``tmp -> checkpoint.h5`` (``os.replace``), so a crash at any moment leaves at least one complete generation.
Rotation never replaces a good generation by a bad one: a newest file that this process has not written or
verified itself is verified before it becomes ``.prev``; a damaged one (the run resumed from ``.prev``) is
moved aside to ``checkpoint.damaged.h5`` instead, and ``.prev`` stays. A failed write (a full disk) removes
its temporary file and leaves both generations as they were.
Every file carries the SHA-256 of its payload (the ``meta`` JSON and every dataset's name, dtype, shape and
bytes); a truncated or corrupted file fails the check on load and the previous generation is used.
"""
from __future__ import annotations

import copy
import errno
import hashlib
import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np

from . import log, runlog
from .config import drop_retired
from .errors import ConfigError, PardemError
from .schema import LATER_KEYS, default_of
from .state import LATER_FIELDS, PER_PARTICLE, ParticleState

FORMAT = "pardem-checkpoint-1"
LATEST = "checkpoint.h5"
PREVIOUS = "checkpoint.prev.h5"
DAMAGED = "checkpoint.damaged.h5"
#: files pardem writes into a run folder (``--fresh`` deletes exactly these)
RUN_FILES = ("config.json", "snapshots.h5", "final.h5", LATEST, PREVIOUS, "config.json.tmp", "final.h5.tmp",
             LATEST + ".tmp", "snapshots.damaged.h5", "snapshots.h5.tmp", DAMAGED)
#: scenario keys that may differ when a run is resumed: the length of the run, what is written and how the
#: domain is split over ranks (the rank count may change too), not physics
RESUMABLE_KEYS = ("simulation.duration", "output.", "decomposition.")


class CheckpointError(PardemError):
    """A checkpoint file is missing, truncated, corrupted or of another format."""


# -- capture and write ---------------------------------------------------------------------------------------
def gathered_history(sim):
    """The ball-ball history of all ranks on the root as (sorted unique keys, values); (None, None) elsewhere.

    A contact between a local and a ghost is held by both ranks, with bit-identical values: one copy is kept."""
    keys, hist = sim.nlist.history_table()
    keys = sim.domain.gather_array(keys)
    hist = sim.domain.gather_array(hist)
    if not sim.domain.is_root:
        return None, None
    keys, first = np.unique(keys, return_index=True)
    return keys, hist[first].reshape(-1, 6)


def capture(sim, runner: dict | None = None) -> dict | None:
    """The checkpoint payload of ``sim`` on the root (None on other ranks); collective (gathers).

    ``runner`` is the runner's JSON-serialisable progress (next snapshot, interval, whether the run ended)."""
    state = sim.gathered()
    keys, hist = gathered_history(sim)
    if not sim.domain.is_root:
        return None
    try:
        schedule = json.loads(json.dumps(sim.schedule))
    except (TypeError, ValueError) as e:
        raise TypeError(f"sim.schedule must be JSON-serialisable to be checkpointed: {e}") from None
    files = {str(i): _file_digest(p["file"]) for i, p in enumerate(sim.cfg.get("particles", [])) if "file" in p}
    wall_files = {str(i): _file_digest(w["file"]) for i, w in enumerate(sim.cfg.get("walls", [])) if "file" in w}
    meta = {"format": FORMAT, "particle_files": files, "wall_files": wall_files, "time": sim.time,
            "steps": sim.steps, "dt": sim.dt,
            "dt_stale": sim._dt_stale, "rng": sim.rng.bit_generator.state, "schedule": schedule, "config": sim.cfg,
            "runner": runner or {}, "ranks": sim.domain.size, "wall_names": list(sim.walls.names),
            "order_grid": sim.order.grid}
    if sim.walls.mesh is not None:  # the placed triangles, so that a restore from a changed mesh is refused
        meta["mesh_triangles"] = hashlib.sha256(sim.walls.mesh.ref.tobytes()).hexdigest()
    arrays = {f"particles/{f}": getattr(state, f)[: state.n_local] for f in PER_PARTICLE}
    arrays.update({"contacts/key": keys, "contacts/history": hist, "walls/kind": sim.walls.kind,
                   "walls/geometry": sim.walls.geom, "walls/velocity": sim.walls.velocity, "walls/cp": sim.walls.cp})
    return {"meta": meta, "arrays": {k: np.ascontiguousarray(v) for k, v in arrays.items()}}


_DIGESTS: dict = {}


def _file_digest(path: str) -> str | None:
    """SHA-256 of a particle or mesh file (cached by path, size and mtime), so that a resumed run may find the
    same file at another path; None when it cannot be read."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _DIGESTS:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _DIGESTS[key] = h.hexdigest()
    return _DIGESTS[key]


def _meta_text(meta: dict) -> str:
    return json.dumps(meta, sort_keys=True)


def digest(meta_text: str, arrays: dict) -> str:
    """SHA-256 of a payload: the meta JSON, then every array (sorted by name) as name, dtype, shape, bytes."""
    h = hashlib.sha256(meta_text.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write(out_dir, payload: dict, log=None) -> Path:
    """Write a payload (from :func:`capture`) as the newest generation; the old newest becomes ``.prev`` if it
    is sound, else it is moved to ``checkpoint.damaged.h5`` (one line through ``log``) and ``.prev`` kept.
    An OSError while writing (no space left) removes the temporary file and is raised as is."""
    out_dir = Path(out_dir)
    path = out_dir / LATEST
    tmp = out_dir / (LATEST + ".tmp")
    text = _meta_text(payload["meta"])
    image = _image(payload, text)
    try:
        free = shutil.disk_usage(out_dir).free
    except OSError:
        free = None
    if free is not None and free < len(image):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    try:
        # the file is built in memory and written with plain I/O: a full disk is one clean OSError, never an
        # HDF5 library left half-way through a write (which can crash the process)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
    except BaseException:
        tmp.unlink(missing_ok=True)  # frees the space; both generations are untouched
        raise
    if path.exists():
        if _sound(path):
            os.replace(path, out_dir / PREVIOUS)
            _remember(out_dir / PREVIOUS)
        else:
            os.replace(path, out_dir / DAMAGED)
            (log or _warn)(f"pardem: {LATEST} is damaged; moved to {DAMAGED}, {PREVIOUS} kept as the previous "
                           "generation")
    os.replace(tmp, path)
    _fsync_dir(out_dir)
    _remember(path)
    return path


def _image(payload: dict, text: str) -> bytes:
    """The bytes of the checkpoint's HDF5 file, built in memory (h5py's core driver)."""
    with h5py.File(f"checkpoint-{id(payload)}.h5", "w", driver="core", backing_store=False) as f:
        f.attrs["format"] = FORMAT
        f.attrs["time"] = payload["meta"]["time"]   # for h5ls; the loader reads the hashed meta
        f.attrs["step"] = payload["meta"]["steps"]
        f.attrs["meta"] = text
        for name, a in payload["arrays"].items():
            f.create_dataset(name, data=a)
        f.attrs["sha256"] = digest(text, payload["arrays"])
        f.flush()
        return f.id.get_file_image()


#: checkpoint files this process wrote or verified: path -> (device, inode, size, mtime)
_VERIFIED: dict = {}


def _stamp(path: Path):
    st = os.stat(path)
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def _remember(path: Path) -> None:
    try:
        _VERIFIED[str(path)] = _stamp(path)
    except OSError:
        pass


def _sound(path: Path) -> bool:
    """True when ``path`` is a complete checkpoint: one this process wrote or loaded (and not changed since),
    else verified now (:func:`load`)."""
    try:
        if _VERIFIED.get(str(path)) == _stamp(path):
            return True
    except OSError:
        return False
    try:
        load(path)
        return True
    except CheckpointError:
        return False


def save(sim, out_dir, runner: dict | None = None) -> None:
    """Capture and write a checkpoint (collective: every rank calls it; the root writes)."""
    payload = capture(sim, runner)
    if sim.domain.is_root:
        write(out_dir, payload)
    sim.domain.barrier()


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- load and verify -----------------------------------------------------------------------------------------
def load(path) -> dict:
    """Read and verify one checkpoint file; raises CheckpointError saying what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path.name}: missing")
    arrays = {}
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise CheckpointError(f"{path.name}: not a {FORMAT} file")
            text = f.attrs["meta"]
            stored = f.attrs["sha256"]

            def grab(name, obj):
                if isinstance(obj, h5py.Dataset):
                    arrays[name] = obj[()]
            f.visititems(grab)
    except CheckpointError:
        raise
    except Exception as e:  # h5py raises OSError, KeyError, RuntimeError ... on damaged files
        raise CheckpointError(f"{path.name}: unreadable ({type(e).__name__}: {str(e).splitlines()[0][:120]})") \
            from None
    if isinstance(text, bytes):
        text = text.decode()
    if digest(text, arrays) != stored:
        raise CheckpointError(f"{path.name}: checksum mismatch (the file is corrupted)")
    meta = json.loads(text)
    _remember(path)
    return {"meta": meta, "arrays": arrays, "path": str(path)}


def load_latest(out_dir, log=None) -> dict:
    """The newest valid generation in ``out_dir``; a damaged newest one is reported through ``log`` (one line)
    and the previous one used. Raises CheckpointError when neither is usable."""
    out_dir = Path(out_dir)
    try:
        return load(out_dir / LATEST)
    except CheckpointError as e:
        first = str(e)
    try:
        ck = load(out_dir / PREVIOUS)
    except CheckpointError as e:
        raise CheckpointError(f"{out_dir}: no usable checkpoint ({first}; {e}); start over with --fresh") from None
    (log or _warn)(f"pardem: {first}; using {PREVIOUS} (t = {ck['meta']['time']:.6g} s, "
                     f"step {ck['meta']['steps']})")
    return ck


def _warn(line: str) -> None:
    from . import log
    log.warning(line)


def saved_state(ck: dict) -> ParticleState:
    a = ck["arrays"]
    n = len(a["particles/gid"])
    # fields a checkpoint written before they existed lacks: the values that reproduce that run
    fields = {f: np.array(a[f"particles/{f}"]) if f"particles/{f}" in a else
              np.full((n, *LATER_FIELDS[f][2]), LATER_FIELDS[f][0], LATER_FIELDS[f][1]) for f in PER_PARTICLE}
    s = ParticleState(**fields)
    s.n_local = s.n
    return s


def has_checkpoint(out_dir) -> bool:
    out_dir = Path(out_dir)
    return (out_dir / LATEST).exists() or (out_dir / PREVIOUS).exists()


# -- resume --------------------------------------------------------------------------------------------------
def _resumable(path: str) -> bool:
    return any(path == k or (k.endswith(".") and path.startswith(k)) for k in RESUMABLE_KEYS)


def _first_difference(old, new, path=""):
    """The first key (dotted, ``walls[2].velocity``) whose value differs, or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            sub = f"{path}.{k}" if path else k
            if _resumable(sub):
                continue
            if k not in old or k not in new:
                return sub, old.get(k), new.get(k)
            d = _first_difference(old[k], new[k], sub)
            if d:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new) and \
            all(isinstance(x, dict) for x in old + new):
        for i, (a, b) in enumerate(zip(old, new)):
            d = _first_difference(a, b, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if old == new else (path, old, new)


def resumed_config(saved: dict, new: dict, files: dict | None = None, wall_files: dict | None = None) -> dict:
    """The configuration a resumed run continues with: the saved one, with the keys that may change on resume
    (``simulation.duration``, ``output.*``, ``decomposition.*``) taken from the new scenario. Any other
    difference is a ConfigError naming the key. ``neighbor.skin`` unset in the new scenario means the default rule, which the saved run
    resolved: it matches the saved value. A particle file may be at another path if its contents are the same
    (``files``: SHA-256 per particle entry, as saved), and so may a mesh wall's STL file (``wall_files``). A key the saved scenario lacks because it did not exist
    then takes the value of :data:`pardem.schema.LATER_KEYS`, the behaviour of that run: a checkpoint written
    before ``neighbor.reorder_interval`` existed continues without spatial reorders (0), in the gid order it was
    written with, and one written before ``[resting]`` without resting particles. A new scenario that leaves
    such a key at its default continues the run that way (a note says so when the default differs); one that
    sets it to another value is a ConfigError naming the key. With ``resting.enabled`` false in both, the other
    ``resting`` keys do nothing, and the saved ones are kept whatever the new scenario says. Keys of
    :data:`pardem.schema.RETIRED_KEYS` (measures, which changed no step) are dropped from the saved one."""
    new = copy.deepcopy(new)
    saved = drop_retired(copy.deepcopy(saved))  # measures that no longer exist changed no step of the saved run
    compare = copy.deepcopy(new)
    for dotted, value in LATER_KEYS.items():  # a run saved before these keys existed ran as these values say
        section, key = dotted.split(".")
        if key in saved.get(section, {}) or section not in new:  # a section of another scenario kind
            continue
        saved.setdefault(section, {})[key] = value
        asked = compare.get(section, {}).get(key, default_of(dotted))
        if asked == default_of(dotted) and asked != value:
            compare.setdefault(section, {})[key] = value
            log.info(f"pardem: the run being resumed was saved before {dotted} existed; it continues with "
                     f"{dotted} = {value!r}, as it ran")
    if not saved.get("resting", {}).get("enabled", False) and not compare.get("resting", {}).get("enabled", False):
        compare["resting"] = copy.deepcopy(saved.get("resting", {}))  # the scheme off on both sides: its settings do nothing
    if compare.get("neighbor", {}).get("skin") is None and "neighbor" in saved:
        compare.setdefault("neighbor", {})["skin"] = saved["neighbor"]["skin"]
    for section, digests in (("particles", files), ("walls", wall_files)):
        for i, (a, b) in enumerate(zip(saved.get(section, []), compare.get(section, []))):
            if "file" in a and "file" in b and a["file"] != b["file"] and (digests or {}).get(str(i)) and \
                    _file_digest(b["file"]) == digests[str(i)]:
                b["file"] = a["file"]
    d = _first_difference(saved, compare)
    if d:
        key, was, now = d
        raise ConfigError(key, f"differs from the checkpoint being resumed ({was!r} there, {now!r} here); only "
                               "simulation.duration, output.* and decomposition.* may change on resume; start over "
                               "with --fresh")
    out = copy.deepcopy(saved)
    out["particles"] = new["particles"]  # equal but for where the same files are now
    out["simulation"]["duration"] = new["simulation"]["duration"]
    out["output"] = new["output"]
    out.pop("decomposition", None)
    if "decomposition" in new:
        out["decomposition"] = new["decomposition"]
    return out


def restore(ck: dict, cfg: dict, domain=None):
    """A Simulation continuing from checkpoint ``ck`` with configuration ``cfg`` (see :func:`resumed_config`).

    Every rank passes the same (whole) checkpoint; the domain hands each rank its particles."""
    from .build import build_walls, contact_params
    from .simulation import Simulation
    meta = ck["meta"]
    a = ck["arrays"]
    # the start-of-run check of a fixed step against the critical one was passed when the run began; the saved
    # state (more contacts) must not refuse to continue what the uninterrupted run would have done
    build_cfg = dict(cfg, simulation=dict(cfg["simulation"], allow_unstable_timestep=True))
    # the walls where they were saved, before the first neighbour build (it finds the ball-wall candidates)
    walls = build_walls(cfg["walls"], contact_params(cfg["contact"]))
    if list(walls.kind) != list(a["walls/kind"]):
        raise CheckpointError(f"{ck['path']}: the walls do not match the scenario's")
    walls.cp[:] = a["walls/cp"]
    walls.geom[:] = a["walls/geometry"]
    walls.velocity[:] = a["walls/velocity"]
    saved_mesh = meta.get("mesh_triangles")
    if saved_mesh is not None and hashlib.sha256(walls.mesh.ref.tobytes()).hexdigest() != saved_mesh:
        raise CheckpointError(f"{ck['path']}: the mesh walls' triangles differ from the checkpoint's (an STL file "
                              "changed); start over with --fresh")
    walls.place()  # mesh triangles where the saved pose puts them, before the first candidates
    sim = Simulation(build_cfg, domain=domain, state=saved_state(ck), walls=walls)
    sim.cfg = cfg
    sim.restore(meta["time"], meta["steps"], meta["dt"], meta["dt_stale"], meta["rng"], meta["schedule"],
                a["walls/geometry"], a["walls/velocity"], (a["contacts/key"], a["contacts/history"].reshape(-1, 6)))
    grid = meta.get("order_grid")  # the spatial order's grid of the last reorder (pardem/order.py)
    sim.order.grid = tuple(grid) if grid is not None else None
    sim.restart = dict(meta["runner"], time=meta["time"], steps=meta["steps"], path=ck["path"])
    return sim


def resume(out_dir, cfg: dict, domain=None, log=None):
    """The Simulation continuing the run in ``out_dir`` with the (validated) new scenario ``cfg``, or None
    when ``out_dir`` holds no checkpoint. The root picks the generation (and reports a damaged one); every
    rank then reads that file."""
    from .domain import SerialDomain
    dom = domain or SerialDomain()
    choice = None
    if dom.is_root:
        if has_checkpoint(out_dir):
            try:
                choice = load_latest(out_dir, log)["path"]
            except CheckpointError as e:
                choice = e
        else:
            choice = ""
    choice = dom.bcast(choice)
    if isinstance(choice, CheckpointError):
        raise choice
    if not choice:
        return None
    ck = load(choice)
    new_cfg = resumed_config(ck["meta"]["config"], cfg, ck["meta"].get("particle_files"),
                             ck["meta"].get("wall_files"))
    duration = new_cfg["simulation"]["duration"]
    same = duration == ck["meta"]["runner"].get("duration")  # a finished run may end a little after it
    if not same and duration < ck["meta"]["time"] - 1e-3 * ck["meta"]["dt"]:
        raise ConfigError("simulation.duration", f"{new_cfg['simulation']['duration']:.6g} s is before the "
                          f"checkpoint being resumed (t = {ck['meta']['time']:.6g} s); start over with --fresh")
    return restore(ck, new_cfg, dom)


def clear_run(out_dir) -> None:
    """Delete the files pardem wrote into a run folder (``--fresh``), its run log too; other files are left
    alone."""
    out_dir = Path(out_dir)
    runlog.clear_run_log(out_dir)
    for name in RUN_FILES:
        p = out_dir / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def open_run(out_dir, cfg: dict, domain=None, fresh: bool = False, log=None):
    """The simulation for ``pardem run SCENARIO --out out_dir``: resumed from the folder's checkpoint when it
    holds one (one line through ``log`` says from where), else None (the caller builds a fresh one). With
    ``fresh`` the folder's old run is not looked at: the caller deletes it (:func:`clear_run`) only once the new
    run is built and checked, so a bad input never costs the old run. A folder with run output but no
    checkpoint is refused rather than overwritten."""
    from .domain import SerialDomain
    dom = domain or SerialDomain()
    out_dir = Path(out_dir)
    if log is None:  # the resume notice shows with --quiet too: a batch log must say that a job went on
        from . import log as logmod
        log = logmod.result
    if fresh:
        return None
    sim = resume(out_dir, cfg, dom, log=_warn)
    if sim is None:
        leftover = dom.bcast(holds_output(out_dir) if dom.is_root else None)
        if leftover:
            raise PardemError(f"{out_dir} holds the output of a run but no checkpoint to resume from; "
                              "start over with --fresh")
        return None
    if dom.is_root:
        log(f"pardem: resuming {out_dir} from {Path(sim.restart['path']).name} at t = {sim.time:.6g} s "
            f"(step {sim.steps})")
    return sim


def holds_output(out_dir) -> bool:
    """True when ``out_dir`` holds snapshots after step 0 or a final state of a run (a series with nothing
    after step 0 is no output to keep: a run killed before its first checkpoint starts again)."""
    from .output import holds_snapshots
    out_dir = Path(out_dir)
    return holds_snapshots(out_dir) or (out_dir / "final.h5").exists()
