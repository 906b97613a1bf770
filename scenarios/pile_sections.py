"""The keys that the kinds whose pile has sections share (``[field]``, ``[segregation]``): when a section holds
too few particles to be read (``min_section_particles``) and how many bootstrap resamples give the interval of
its D values (``bootstrap_resamples``; :mod:`postproc.sections`), and what results.json's ``measure`` keeps of
them (:func:`stats_spec`)."""
from __future__ import annotations

from pardem import config as cfgmod
from pardem.config import Key
from postproc.sections import BOOTSTRAP, MIN_PARTICLES, few_reason

SECTION_KEYS = {
    "min_section_particles": Key("int", MIN_PARTICLES, "particles", "a section (or layer by depth) of fewer "
                                 "particles is flagged few_particles; a pile section of fewer makes the run a "
                                 "reduced one", lo=0),
    "bootstrap_resamples": Key("int", BOOTSTRAP["resamples"], "resamples", "bootstrap resamples of each "
                               "section's particles (with replacement) for the 95 % percentile interval of its D "
                               "values, seed fixed and recorded in results.json's measure; 0: no interval", lo=0),
}


def later_keys(section: str) -> None:
    """A run folder saved before these keys resumes with their defaults (they measure, they move no particle)."""
    for name, key in SECTION_KEYS.items():
        cfgmod.LATER_KEYS[f"{section}.{name}"] = key.default


def stats_spec(section_cfg: dict) -> dict:
    """``min_particles`` and ``bootstrap`` of the measure (results.json's ``measure``) from the kind's section
    of a resolved scenario (an older config.json without these keys: the defaults)."""
    return {"min_particles": int(section_cfg.get("min_section_particles", MIN_PARTICLES)),
            "bootstrap": {**BOOTSTRAP, "resamples": int(section_cfg.get("bootstrap_resamples",
                                                                        BOOTSTRAP["resamples"]))}}


def few_sections(results: dict) -> list:
    """The reduced-run reason of a pile whose sections hold fewer particles than the measure's minimum."""
    return few_reason(results.get("sections") or {}, (results.get("measure") or {}).get("min_particles",
                                                                                         MIN_PARTICLES))
