"""The registry through which the rooms above the engine plug into it.

The engine (``pardem/``) imports none of ``decomposition``, ``scenarios`` or ``postproc``. They register
themselves here instead, found as Python entry points of the group ``pardem.plugins`` (``pyproject.toml``,
``[project.entry-points."pardem.plugins"]``), as pytest plug-ins and xarray backends are: each entry point is a
function ``register()`` that calls the ``add_*`` / ``set_*`` functions below. :func:`load` calls every one
once, in the order of their names, so the schema and the command list are the same whatever was imported
before. An installed package of one's own (a scenario kind, a command) plugs in the same way, without a change
to pardem.

What can be registered:

- commands of the ``pardem`` command line (:func:`add_command`): ``export``, ``post``, ``calibrate``;
- the parallel launch (:func:`set_parallel`): the domain of this process, the abort of every rank, and whether
  several ranks run (``decomposition``); without it the engine runs on :class:`pardem.domain.SerialDomain`;
- scenario kinds that run their own schedule (:func:`add_kind_runner`; their sections go through
  :func:`pardem.config.register_kind`);
- the reader of ``pardem run --parameters FILE:NAME`` (:func:`set_parameters_reader`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

#: the entry-point group
GROUP = "pardem.plugins"


@dataclass(frozen=True)
class Command:
    """A subcommand: ``arguments(parser)`` adds its options, ``run(args) -> exit status`` runs it; ``order`` places
    it in ``pardem --help``."""

    name: str
    help: str
    arguments: Callable
    run: Callable
    order: int = 100


COMMANDS: dict[str, Command] = {}
#: scenario kind -> run_file(path, overrides, out_dir, progress, domain, fresh) -> exit status
KIND_RUNNERS: dict[str, Callable] = {}
_hooks: dict[str, Callable] = {}
_loaded: list[str] = []
_state = {"loading": False, "done": False}


def load() -> list[str]:
    """Call every registered plug-in's ``register()`` once (later calls do nothing); returns their names.

    A plug-in that cannot be imported (a missing optional dependency) is left out, as an uninstalled one is."""
    if _state["done"] or _state["loading"]:
        return list(_loaded)
    _state["loading"] = True
    try:
        from importlib.metadata import entry_points
        for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
            if ep.name in _loaded:
                continue
            try:
                register = ep.load()
            except ImportError:
                continue
            register()
            _loaded.append(ep.name)
    finally:
        _state["loading"] = False
    _state["done"] = True
    return list(_loaded)


def missing_text() -> str:
    """What to say when a name that a plug-in would register is unknown: empty when plug-ins are loaded, else
    how to register them (an install made before they were entry points)."""
    if load():
        return ""
    return (" (no pardem plug-ins are registered: reinstall pardem, `pip install -e .` in its folder, so that "
            "its entry points are written)")


def add_command(name: str, help: str, arguments: Callable, run: Callable, order: int = 100) -> None:
    """Register the subcommand ``pardem NAME``."""
    COMMANDS[name] = Command(name, help, arguments, run, order)


def add_kind_runner(kind: str, run_file: Callable) -> None:
    """Register the function that ``pardem run`` hands a scenario file of ``kind`` to."""
    KIND_RUNNERS[kind] = run_file


def set_parallel(make_domain: Callable, abort: Callable, world_size: Callable) -> None:
    """Register the parallel launch: ``make_domain()`` (the domain of this process), ``abort(message, code) ->
    bool`` (under MPI: print the message with the rank and end every rank; False when serial) and
    ``world_size()`` (the number of ranks launched)."""
    _hooks.update(make_domain=make_domain, abort=abort, world_size=world_size)


def set_parameters_reader(read: Callable) -> None:
    """Register ``read("FILE:NAME") -> ["section.key=value", ...]`` for ``pardem run --parameters``."""
    _hooks["parameters"] = read


def make_domain():
    """The domain of this process: the registered parallel one, else the serial stand-in."""
    load()
    if "make_domain" in _hooks:
        return _hooks["make_domain"]()
    from .domain import SerialDomain
    return SerialDomain()


def parallel_abort(message: str, code: int) -> bool:
    """Under MPI with several ranks: print ``message`` with this rank and end every rank with ``code`` (does not
    return). Serial, or with no parallel plug-in: False."""
    abort = _hooks.get("abort")
    return bool(abort(message, code)) if abort is not None else False


def world_size() -> int:
    """The number of ranks this process was launched with (1 without a parallel plug-in)."""
    size = _hooks.get("world_size")
    return int(size()) if size is not None else 1


def parameters_reader() -> Callable | None:
    load()
    return _hooks.get("parameters")
