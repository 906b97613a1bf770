"""Mutation audit: does the test suite notice when the physics breaks?

Each entry of :data:`MUTATIONS` is a one-line change of pardem's code that a correct physics test must notice
(a wrong contact law, a dropped damping term, a neighbour list rebuilt too late, a history lost in migration,
...), with the test files meant to catch it. The script copies the repository (without .git, .venv and the
caches) to a scratch folder, then, for each mutation in turn, applies it there, runs the named test files
against the scratch copy (``PYTHONPATH`` points at it; tests/mpi files under ``mpiexec -n 2``, tests/mpi_ranks
files under ``mpiexec -n 3``), restores the file
and records whether the run failed. A mutation is *caught* when the tests fail with it. Before any mutation the
same test files are run once on the unchanged copy (``--no-baseline`` skips this): a file that fails already
would catch everything.

Usage, from the repository root, with the test venv (it is run on demand, not by tests/run.sh: the whole list
takes 10-15 minutes on two shared cores):

    .venv/bin/python tests/mutations.py                   # every mutation, a table at the end
    .venv/bin/python tests/mutations.py --list            # the mutations and their test files
    .venv/bin/python tests/mutations.py shear_frame ghost_reach   # some of them, by name
    .venv/bin/python tests/mutations.py --scratch /tmp/m  # where the copy goes (default: a new temp folder)

The exit status is 0 when every mutation was caught, 1 otherwise. A mutation whose line
is no longer in its file (the code moved or changed) is reported as ``missing``: update its entry. Numba's
cache of the copy is keyed by a digest of the kernel sources (pardem/jit.py), so a mutated kernel is always
recompiled and never runs from a stale cache. See tests/README.md.
"""
from __future__ import annotations

import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", ".pytest_cache", "*.egg-info", "runs")


@dataclass(frozen=True)
class Mutation:
    name: str
    what: str            # the broken physics, in words
    path: str            # file, relative to the repository root
    old: str             # the exact text of the line (or part of it) as it is; must occur once
    new: str             # its replacement
    tests: tuple         # test files (globs allowed, or file::test) that must catch it; tests/mpi/* on 2 ranks,
                         # tests/mpi_ranks/* on 3
    note: str = ""


MUTATIONS = (
    Mutation("shear_frame", "shear history not rotated into the new contact plane", "pardem/contact_law.py",
             "sx, sy, sz = rotate_into_plane(hist[k, 0], hist[k, 1], hist[k, 2], nx, ny, nz)",
             "sx, sy, sz = hist[k, 0], hist[k, 1], hist[k, 2]",
             ("tests/test_contact_frame.py",)),
    Mutation("rot_damping", "rotational local damping dropped", "pardem/integrate.py",
             "mc -= alpha * abs(mc) * math.copysign(1.0, wi)", "mc = mc",
             ("tests/test_rotational_damping.py",)),
    Mutation("rolling_limit_dashpot", "rolling limit from the total normal force, dashpot included",
             "pardem/contact_law.py", "clamp_magnitude(mx, my, mz, mur * rbar * fn_spring)",
             "clamp_magnitude(mx, my, mz, mur * rbar * fn_total)",
             ("tests/test_contact_stiffness.py",)),
    Mutation("walls_never_rebuild", "a moving wall never asks for a rebuild", "pardem/simulation.py",
             "return g.shape != ref.shape or moved_since(g, ref, (0.5 * self.nlist.skin) ** 2)", "return False",
             ("tests/test_moving_wall_rebuild.py",)),
    Mutation("depth_ignored", "a particle near the free surface rests all the same", "pardem/resting.py",
             "not unready[i] and buried[i]", "not unready[i]",
             ("tests/test_rest_rules.py", "tests/test_surface_depth.py")),
    Mutation("rebuild_full_skin", "neighbour rebuild at a full skin instead of half", "pardem/neighbor.py",
             "> (0.5 * self.skin) ** 2", "> self.skin ** 2",
             ("tests/test_neighbor.py",)),
    Mutation("migrate_one_side", "migrated history sent for one side of the pair only",
             "decomposition/slab_domain.py", "sel = np.isin(klo, g) | np.isin(khi, g)", "sel = np.isin(klo, g)",
             ("tests/mpi/test_rolling_across.py",)),
    Mutation("migrate_first_destination", "migrated history sent to only the first of the ranks particles leave for",
             "decomposition/slab_domain.py", "for d in np.unique(own[move]):", "for d in np.unique(own[move])[:1]:",
             ("tests/mpi_ranks/test_bed_ranks.py",), note="an inner rank sends to both neighbours: 3 ranks"),
    Mutation("ghost_reach", "ghost reach without the skin", "decomposition/slab_domain.py",
             "reach = ghost_reach(state.radius[:n], *self._reach)",
             "reach = ghost_reach(state.radius[:n], self._reach[0], 0.0)",
             ("tests/mpi/test_equal_bed.py",)),
    Mutation("crit_rolling", "rolling stiffness left out of the critical-step sums", "pardem/forces.py",
             "kr = ks * (r1 * r2 / rsum) ** 2 if cp[CP_ROLLING] != 0.0 else 0.0", "kr = 0.0",
             ("tests/test_timestep.py",)),
    Mutation("restart_wall_velocity", "wall velocity restored from the scenario, not the checkpoint",
             "pardem/checkpoint.py",
             'a["walls/geometry"], a["walls/velocity"], (a["contacts/key"]',
             'a["walls/geometry"], build_walls(cfg["walls"], contact_params(cfg["contact"])).velocity, '
             '(a["contacts/key"]',
             ("tests/test_scenario_resume.py::test_repose_checkpoint_during_the_lift_resumes_as_straight",)),
    Mutation("section_depth", "segregation surface layer twice as deep", "postproc/slope.py",
             "upper = level >= surface_at(s, surf) - surface_depth",
             "upper = level >= surface_at(s, surf) - 2.0 * surface_depth",
             ("tests/test_scenario_segregation.py", "tests/test_postproc_sections.py")),
    Mutation("section_swap", "segregation surface and below swapped", "postproc/slope.py",
             "return (col + 1 + 3 * (~upper)).astype(np.int8)", "return (col + 1 + 3 * upper).astype(np.int8)",
             ("tests/test_scenario_segregation.py", "tests/test_postproc_sections.py")),
    # the resting rules of pardem/resting.py, one at a time (tests/test_rest_rules.py)
    Mutation("rest_no_speed", "a fast particle counted as quiet", "pardem/resting.py",
             "slow[i] = vv < s2 and ww < s2", "slow[i] = ww < s2", ("tests/test_rest_rules.py",)),
    Mutation("rest_no_spin", "a spinning particle counted as quiet", "pardem/resting.py",
             "slow[i] = vv < s2 and ww < s2", "slow[i] = vv < s2", ("tests/test_rest_rules.py",)),
    Mutation("rest_no_force", "the unbalanced-force criterion dropped", "pardem/resting.py",
             "ok = ff < (fmax_per_kg * mass[i]) ** 2", "ok = True", ("tests/test_rest_rules.py",)),
    Mutation("rest_no_count", "one quiet check enough", "pardem/resting.py",
             "quiet[i] = min(r + 1, checks) if ok else 0", "quiet[i] = checks if ok else 0",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_no_touch", "a particle touching nothing may rest", "pardem/resting.py",
             "elif quiet[i] >= checks and touches[i] and not moved_by[i] and not unready[i] and buried[i]:",
             "elif quiet[i] >= checks and not moved_by[i] and not unready[i] and buried[i]:",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_no_moved_by", "a particle beside a moving one or on a moving wall may rest",
             "pardem/resting.py",
             "elif quiet[i] >= checks and touches[i] and not moved_by[i] and not unready[i] and buried[i]:",
             "elif quiet[i] >= checks and touches[i] and not unready[i] and buried[i]:", ("tests/test_rest_rules.py",)),
    Mutation("rest_no_readiness", "the partners' readiness ignored", "pardem/resting.py",
             "elif quiet[i] >= checks and touches[i] and not moved_by[i] and not unready[i] and buried[i]:",
             "elif quiet[i] >= checks and touches[i] and not moved_by[i] and buried[i]:",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_ready_early", "a partner ready one check early", "pardem/resting.py",
             "ready[i] = slow[i] and r + 1 >= checks", "ready[i] = slow[i] and r + 2 >= checks",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_no_wake", "a resting particle never wakes at a check", "pardem/resting.py",
             "out[i] = 0 if (moved_by[i] or not touches[i]) else ASLEEP", "out[i] = ASLEEP",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_wall_still", "a moving wall taken as still", "pardem/resting.py",
             "if not wall_still(kind[q], geom[q], wvel, q):  # a moving wall, or a turning mesh", "if False:",
             ("tests/test_rest_rules.py",)),
    Mutation("rest_wake_loses", "going to rest wins over a wake mark", "pardem/resting.py",
             "if wake[i] and r == ASLEEP:", "if False:", ("tests/test_rest_rules.py",)),
    Mutation("rest_energy_float_sum", "rest criterion's kinetic energy as a float sum over ranks, not exact",
             "scenarios/rest.py", "e = 0.5 * sim.domain.fsum(m * speed2(s.v[:n][sel]))",
             "e = 0.5 * sim.domain.sum(float(np.sum(m * speed2(s.v[:n][sel]))))",
             ("tests/mpi/test_ranks_bitwise.py",)),
    # the derived results of a segregation run (tests/test_derived_results.py)
    Mutation("seg_index_s2", "segregation index from S1 to S2, not to S3", "postproc/measures.py",
             "float(segregation_index(d[p][0], d[p][2]))", "float(segregation_index(d[p][0], d[p][1]))",
             ("tests/test_derived_results.py",)),
    Mutation("seg_index_denominator", "segregation index relative to the bottom section's D value",
             "postproc/psd.py", "return 100.0 * (np.asarray(bottom, float) - top) / top",
             "return 100.0 * (np.asarray(bottom, float) - top) / np.asarray(bottom, float)",
             ("tests/test_derived_results.py",)),
    Mutation("d50_error_section", "D50 percent error against the lab taken from the next section",
             "postproc/measures.py", "percent_error(d[50][int(k[1]) - 1], v)", "percent_error(d[50][int(k[1])], v)",
             ("tests/test_derived_results.py",)),
    # the upscaling of mu and mu_r against Dmax with weights (tests/test_upscale_weights.py)
    Mutation("upscale_weight_sd", "upscaling trend weighted by 1/sd instead of 1/sd^2", "scenarios/calibration/fit.py",
             "w = 1.0 / sd**2 if known.all() else np.ones_like(p)", "w = 1.0 / sd if known.all() else np.ones_like(p)",
             ("tests/test_upscale_weights.py",)),
    Mutation("upscale_unweighted", "upscaling trends fitted without the specimens' sds",
             "scenarios/calibration/driver.py", '[specimens[n][p + "_sd"] for n in names], form)', "None, form)",
             ("tests/test_upscale_weights.py",)),
    Mutation("upscale_no_chi2_scale", "trend covariance not scaled by a reduced chi-square above 1",
             "scenarios/calibration/fit.py", "elif np.isfinite(chi2) and chi2 > 1.0:", "elif False:",
             ("tests/test_upscale_weights.py",)),
    Mutation("rolling_twist", "rolling increment from the whole relative spin, twist about the normal included",
             "pardem/contact_law.py", "on = ox * nx + oy * ny + oz * nz", "on = 0.0",
             ("tests/test_rolling_twist.py",)),
    # the field pile's sections against the sizes put in them (tests/test_field_sections_sizes.py)
    Mutation("field_sections_by_count", "field sections' sieve curves weighted by particle count, not mass",
             "postproc/measures.py", "x[new, 0], top[new], 2e3 * radius[new], mass[new],",
             "x[new, 0], top[new], 2e3 * radius[new], np.ones(int(new.sum())),",
             ("tests/test_field_sections_sizes.py",)),
    Mutation("field_fixed_measured", "the fixed face layer measured with the pile", "postproc/measures.py",
             "    new = ~fixed\n", "    new = np.ones_like(fixed)\n", ("tests/test_field_sections_sizes.py",)),
    Mutation("d_value_linear", "D values interpolated linearly in size between sieves, not in log size",
             "postproc/psd.py", "val = np.exp(logs[im] + f * (logs[i] - logs[im]))",
             "val = sieves[im] + f * (sieves[i] - sieves[im])",
             ("tests/test_field_sections_sizes.py", "tests/test_derived_results.py")),
    # how well a section's D values are known (tests/test_field_sections_sizes.py, tests/test_derived_results.py)
    Mutation("bootstrap_no_resampling", "each bootstrap resample the section's own particles, not drawn with "
             "replacement", "postproc/sections.py", "draw = rng.integers(0, idx.size, (b, idx.size))",
             "draw = np.tile(np.arange(idx.size), (b, 1))",
             ("tests/test_field_sections_sizes.py", "tests/test_derived_results.py")),
    Mutation("bootstrap_by_count", "bootstrap resamples' curves weighted by count, not mass", "postproc/sections.py",
             "weights=mk[draw].ravel(),", "weights=np.ones(draw.size),",
             ("tests/test_field_sections_sizes.py", "tests/test_derived_results.py")),
    Mutation("few_at_the_minimum", "a section of exactly the minimum count flagged", "postproc/sections.py",
             'ds["particles"].values < min_particles', 'ds["particles"].values <= min_particles',
             ("tests/test_field_sections_sizes.py",)),
    Mutation("bounds_from_the_crest", "the crest section's bounds from the crest, not the platform's back",
             "postproc/field.py", "edges[0], edges[-1] = x_lo, x_hi", "edges[-1] = x_hi",
             ("tests/test_field_sections_sizes.py",)),
    Mutation("image_shift_dropped", "a contact through a periodic face computed without its image's shift along x",
             "pardem/forces.py", "        dx += ps[k, 0]", "        dx += 0.0 * ps[k, 0]",
             ("tests/test_periodic.py",)),
    Mutation("rest_check_shift_dropped", "the rest check measures a pair through a periodic face without its "
             "image's shift (a contact through the face is not seen)", "pardem/resting.py",
             "if not pair_touching(x, radius, a, b, ps, k):", "if not pair_touching(x, radius, a, b, ps[:0], k):",
             ("tests/test_periodic_resting.py",)),
    Mutation("moved_search_without_shift", "the rebuild from the moved particles searches the rows at their own "
             "positions, not where their periodic shift places them", "pardem/neighbor.py",
             "find_moved_pairs(x, state.radius", "find_moved_pairs(state.x, state.radius",
             ("tests/test_periodic_resting.py::test_rebuilds_from_the_moved_particles_search_through_the_faces",)),
    Mutation("ghost_shift_dropped", "a ghost sent across the faces of a periodic slab axis without its shift",
             "decomposition/slab.py", "sh[:, axis] = sign * length", "sh[:, axis] = 0.0",
             ("tests/mpi/test_periodic_ranks.py",)),
    Mutation("image_rows_apart", "the rows of a particle and its images ranked apart in the pair order (the two "
             "rows of a contact through a face no longer adjacent: one loses its history at a rebuild)",
             "pardem/neighbor.py", "            last = key[i]\n        rank[i] = r\n    return rank",
             "            last = np.int64(-1)\n        rank[i] = r\n    return rank",
             ("tests/test_periodic_restart.py", "tests/mpi/test_periodic_ranks.py")),
    Mutation("restore_without_images", "a restart builds its pair list without the periodic images (the history "
             "through the faces is lost)", "pardem/simulation.py", "self.nlist.build(self.state, history, "
             "shift=self.domain.shift)", "self.nlist.build(self.state, history)",
             ("tests/test_periodic_restart.py",)),
)


def _files(tree: Path, patterns) -> list:
    """The test files (or ``file::test`` ids) of the copy that the patterns name."""
    out = []
    for p in patterns:
        path, sep, test = p.partition("::")
        out += sorted(os.path.relpath(f, tree) + sep + test for f in glob.glob(str(tree / path)))
    return out


def _run_tests(tree: Path, files: list, python: str, timeout: float) -> tuple:
    """Run the serial files, then the MPI files on 2 ranks, then those of tests/mpi_ranks on 3; returns (failed,
    seconds, last lines)."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    env.pop("NUMBA_CACHE_DIR", None)  # the copy's own digest-keyed cache (pardem/jit.py)
    # the shared benchmark beds beside this repository, not beside the scratch copy (tests/mpi/helpers.py)
    env.setdefault("PARDEM_SHARED_BENCH", str(ROOT.parent / "shared" / "bench"))
    serial = [f for f in files if not f.startswith(("tests/mpi/", "tests/mpi_ranks/"))]
    mpi = [f for f in files if f.startswith("tests/mpi/")]
    ranks = [f for f in files if f.startswith("tests/mpi_ranks/")]
    opts = ["-q", "-x", "-p", "no:cacheprovider", "--timeout=600"]
    mpiexec = str(Path(python).parent / "mpiexec")
    cmds = []
    if serial:
        cmds.append([python, "-m", "pytest", *opts, *serial])
    if mpi:
        cmds.append([mpiexec, "-n", "2", python, "-m", "pytest", *opts, *mpi])
    if ranks:
        cmds.append([mpiexec, "-n", "3", python, "-m", "pytest", *opts, *ranks])
    t0 = time.monotonic()
    failed, tail = False, ""
    for cmd in cmds:
        try:
            p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
            code, text = p.returncode, p.stdout + p.stderr
        except subprocess.TimeoutExpired as e:
            code, text = -1, f"timed out after {timeout:.0f} s\n{e.stdout or ''}"
        if code != 0:
            failed = True
            tail = "\n".join(str(text).strip().splitlines()[-3:])
            break
        tail = str(text).strip().splitlines()[-1] if text.strip() else ""
    return failed, time.monotonic() - t0, tail


def _check_applicable(tree: Path, m: Mutation) -> str | None:
    path = tree / m.path
    if not path.is_file():
        return f"{m.path} not found"
    n = path.read_text().count(m.old)
    return None if n == 1 else f"the line occurs {n} times in {m.path}"


def audit(names, scratch, python, timeout, baseline: bool) -> int:
    chosen = [m for m in MUTATIONS if not names or m.name in names]
    unknown = set(names) - {m.name for m in MUTATIONS}
    if unknown:
        print(f"unknown mutation(s): {', '.join(sorted(unknown))}; see --list", file=sys.stderr)
        return 2
    tree = Path(scratch or tempfile.mkdtemp(prefix="pardem-mutants-")) / "tree"
    if tree.exists():
        shutil.rmtree(tree)
    shutil.copytree(ROOT, tree, ignore=IGNORE)
    print(f"scratch copy: {tree}", flush=True)
    if baseline:
        files = sorted({f for m in chosen for f in _files(tree, m.tests)})
        failed, secs, tail = _run_tests(tree, files, python, timeout)
        print(f"baseline (no mutation), {len(files)} files: {'FAILS' if failed else 'passes'} ({secs:.0f} s)"
              + (f"\n{tail}" if failed else ""), flush=True)
        if failed:
            print("the unchanged code fails these tests: fix that first", file=sys.stderr)
            return 2
    rows = []
    for m in chosen:
        problem = _check_applicable(tree, m)
        files = _files(tree, m.tests)
        if problem:
            rows.append((m, "missing", 0.0, problem, files))
            print(f"{m.name}: missing ({problem})", flush=True)
            continue
        if not files:
            rows.append((m, "no tests", 0.0, "no test file matches " + ", ".join(m.tests), files))
            continue
        path = tree / m.path
        original = path.read_bytes()
        stat = path.stat()
        try:
            path.write_text(original.decode().replace(m.old, m.new))
            failed, secs, tail = _run_tests(tree, files, python, timeout)
        finally:
            path.write_bytes(original)
            os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        verdict = "caught" if failed else "NOT caught"
        rows.append((m, verdict, secs, tail, files))
        print(f"{m.name}: {verdict} ({secs:.0f} s)" + (f"\n    {tail.splitlines()[-1]}" if tail else ""), flush=True)
    print()
    print("| mutation | file | caught by | result | time |")
    print("|---|---|---|---|---|")
    for m, verdict, secs, _, files in rows:
        owner = f" ({m.note})" if m.note else ""
        print(f"| {m.what}{owner} | `{m.path}` | {', '.join(f'`{f}`' for f in files) or '-'} | {verdict} | "
              f"{secs:.0f} s |")
    return 0 if all(v == "caught" for _, v, _, _, _ in rows) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="mutations to run (default: all)")
    ap.add_argument("--list", action="store_true", help="print the mutations and exit")
    ap.add_argument("--scratch", help="folder for the scratch copy (default: a new temporary folder)")
    ap.add_argument("--python", default=sys.executable, help="interpreter of the test venv")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per test run")
    ap.add_argument("--no-baseline", action="store_true", help="skip the run on the unchanged copy")
    a = ap.parse_args(argv)
    if a.list:
        for m in MUTATIONS:
            print(f"{m.name}: {m.what} [{m.path}]\n    {m.old!r}\n -> {m.new!r}\n    tests: {', '.join(m.tests)}"
                  + (f"\n    {m.note}" if m.note else ""))
        return 0
    return audit(a.names, a.scratch, a.python, a.timeout, not a.no_baseline)


if __name__ == "__main__":
    sys.exit(main())
