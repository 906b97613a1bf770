"""``pardem post DIR`` for the scenario kinds: each kind's hooks (:class:`postproc.post.KindPost`, the class
attribute ``post`` of its :class:`~scenarios.base.Scenario`) say how its run is measured and drawn; the
pipeline and the pure functions they call are :mod:`postproc`'s.

What each kind writes (its own sections, beside the PSD of all particles that any run gets):

segregation   sections S1-S6 (:mod:`postproc.slope`, :func:`postproc.measures.segregation_measure`) with their
              curves and D values, the per-particle labels, and a D50 field on a cut along the slope
              (``along`` x ``height``, cells of a fifth of the pile height) unless ``--grid`` gives one;
              figures psd.png, d_vs_hi.png, cut.png, d50_field.png, d30_field.png
repose        the cone (:func:`postproc.measures.repose_measure`) and the specimen's curve; figures
              cone.png, psd.png
field_dump    the new pile's slope, crest, toe and sections crest / middle / toe along its face
              (:func:`postproc.measures.field_measure`), per-particle labels and depths, and a D50 field on the
              vertical cut along the dumping direction (x, z; cells of two profile bins) unless ``--grid``
              gives one; figures psd.png, d50_field.png, d30_field.png, cut.png (a section through the mass
              centre) and side.png (every particle from the side, Figure 12); the face's fixed layer left out
drop          the rebound heights of results.json against alpha; figure rebound.png
any run       the PSD of all particles (section ``all``); ``--grid`` fields and d50_field.png, d30_field.png,
              cut.png
"""
from __future__ import annotations

from postproc import post as _post
from postproc.post import KindPost, PostError, report_line  # noqa: F401  (the command's names)

from .base import KINDS


def post_run(run_dir, grid: str | None = None, time: float | None = None, figures_on: bool = True,
             surface_depth: float | None = None) -> dict:
    """Post-process ``run_dir`` with its kind's hooks (:func:`postproc.post.post`, which says what it returns).
    ``surface_depth`` (m, segregation runs): the sections measured with a surface layer of that thickness
    instead of the run's own (``segregation.surface_depth``); the report then says how they differ from
    results.json."""
    return _post.post(run_dir, kind_hooks, grid=grid, time=time, figures_on=figures_on,
                      surface_depth=surface_depth)


def kind_hooks(kind: str):
    """The :class:`postproc.post.KindPost` of a scenario kind (None for a kind that has none)."""
    cls = KINDS.get(kind)
    return cls.post if cls is not None else None


def after_run(out_dir) -> str:
    """The line a scenario preset prints after its summary: where its post-processing went (or why it
    failed: the run and its results.json are complete by then, and ``pardem post`` redoes it)."""
    try:
        return report_line(post_run(out_dir))
    except Exception as e:  # noqa: BLE001  (reported, not hidden: the run's own output is already safe)
        return (f"post-processing failed ({type(e).__name__}: {e}); results.json is complete; "
                f"`pardem post {out_dir}` retries it")
