"""The plug-in registry (pardem/plugins.py): the installed entry points register the kinds, the domain and the
commands; a command of one's own plugs in the same way; a missing registration is one line, not a traceback."""
from __future__ import annotations

from pathlib import Path

import pytest

from pardem import cli, plugins

LAUNCH = Path(__file__).resolve().parents[1] / "examples" / "launch.toml"


def test_the_installed_entry_points_register_the_rooms_above():
    assert plugins.load() == ["decomposition", "scenarios"]  # in the order of their names
    assert set(plugins.COMMANDS) == {"export", "post", "calibrate"}
    assert set(plugins.KIND_RUNNERS) == {"drop", "repose", "segregation", "field_dump"}
    assert plugins.parameters_reader() is not None
    assert plugins.world_size() == 1
    assert type(plugins.make_domain()).__name__ == "SerialDomain"  # one rank: the serial stand-in


def test_the_command_line_lists_the_commands_in_their_order():
    sub = next(a for a in cli.parser()._actions if a.dest == "command")
    assert list(sub.choices) == ["run", "export", "post", "bench", "calibrate", "schema"]


def test_a_registered_command_of_ones_own_runs(monkeypatch, capsys):
    monkeypatch.setitem(plugins.COMMANDS, "hello", plugins.Command(
        "hello", "say hello", lambda q: q.add_argument("name"), lambda a: print(f"hello {a.name}") or 0, 50))
    assert cli.main(["hello", "pile"]) == 0
    assert capsys.readouterr().out == "hello pile\n"


def test_a_command_without_its_plug_in_is_one_line(monkeypatch, capsys):
    monkeypatch.setattr(plugins, "COMMANDS", {})
    monkeypatch.setattr(plugins, "_loaded", [])
    assert cli.main(["post", "runs/x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pardem: error: post: the command is not registered (no pardem plug-ins are registered: "
                   "reinstall pardem, `pip install -e .` in its folder, so that its entry points are written)"]


def test_parameters_without_the_calibration_plug_in_is_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.delitem(plugins._hooks, "parameters")
    assert cli.main(["run", str(LAUNCH), "--out", str(tmp_path / "r"), "--parameters", "c.json:89"]) == 2
    assert "pardem: error: --parameters: no calibration plug-in is registered" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["drop", "repose", "segregation", "field_dump"])
def test_every_kind_says_how_it_is_post_processed(kind):
    from postproc.post import KindPost
    from scenarios.base import KINDS
    assert isinstance(KINDS[kind].post, KindPost)


def test_an_unknown_kind_without_plug_ins_says_how_to_register_them(monkeypatch):
    from pardem import config
    from pardem.errors import ConfigError
    raw = {"scenario": {"kind": "repose_lab"}, "simulation": {"duration": 1.0}, "contact": {}}
    with pytest.raises(ConfigError, match=r"scenario.kind: must be one of .*, got 'repose_lab'$"):
        config.validate(raw)
    monkeypatch.setattr(plugins, "_loaded", [])
    with pytest.raises(ConfigError, match=r"got 'repose_lab' \(no pardem plug-ins are registered: reinstall"):
        config.validate(raw)


def test_version_is_printed_and_agrees_with_the_package(capsys):
    import tomllib

    import pardem
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"pardem {pardem.__version__}\n"
    project = tomllib.loads((LAUNCH.parents[1] / "pyproject.toml").read_text())["project"]
    assert project["version"] == pardem.__version__
