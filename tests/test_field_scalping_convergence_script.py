"""bench/field_scalping_convergence.sh, its wiring: with a stand-in Python that records its calls, the field
preset runs at each scalping size with the same E*, dumps, sides and calibrated values, seed by seed (the cheap
sizes on 2 seeds, 200 mm and the remove mode after them on one), and the table is bench/field_convergence.py
over the run folders, written where it is told. The runs themselves are ordinary `pardem run`s."""
import subprocess
from pathlib import Path

import script_calls

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "field_scalping_convergence.sh"


def settings(call):
    """(name, keys) of each --setting of one resting_validate.py call."""
    out, i = [], 0
    while "--setting" in call[i:]:
        i = call.index("--setting", i) + 1
        j = i + 1
        while j < len(call) and not call[j].startswith("--"):
            j += 1
        out.append((call[i], call[i + 1:j]))
    return out


def test_each_size_runs_with_one_modulus_and_the_table_covers_every_run(tmp_path):
    got = script_calls.calls(SCRIPT, tmp_path, "--ranks", "2")
    validate = [c for c in got if c[0].endswith("resting_validate.py")]
    assert len(validate) == 2
    for c in validate:
        assert c[1].endswith("scenarios/field_dump.toml") and c[2] == str(tmp_path / "runs")
        sets = [c[k + 1] for k, a in enumerate(c) if a == "--set"]
        assert sets == ["field.dumps=10", "contact.effective_modulus=5.8e9", "resting.enabled=false",
                        'field.sides="periodic"']
        assert c[c.index("--parameters") + 1].endswith("docs/calibration/calibration.json:1000")
        assert c[-2:] == ["--ranks", "2"]
    first, second = validate
    assert first[first.index("--seeds") + 1: first.index("--seeds") + 3] == ["2021", "2022"]
    assert settings(first) == [("s600", ["psd.min_size_mm=600"]), ("s400", ["psd.min_size_mm=400"]),
                               ("s300", ["psd.min_size_mm=300"])]
    assert second[second.index("--seeds") + 1] == "2021" and second[second.index("--seeds") + 2] == "--setting"
    assert settings(second) == [("s400", ["psd.min_size_mm=400"]),
                                ("s400_remove", ["psd.min_size_mm=400", 'field.scalping="remove"']),
                                ("s200", ["psd.min_size_mm=200"])]
    table = got[-1]
    assert table[0].endswith("field_convergence.py")
    assert table[table.index("--out") + 1] == str(tmp_path / "runs" / "convergence.json") and "--markdown" in table


def test_a_table_named_is_written_there(tmp_path):
    out = tmp_path / "convergence_10dumps.json"
    got = script_calls.calls(SCRIPT, tmp_path, str(out), "--ranks", "2")
    assert got[-1][got[-1].index("--out") + 1] == str(out)
    assert all(c[-2:] == ["--ranks", "2"] for c in got if c[0].endswith("resting_validate.py"))


def test_without_a_runs_folder_it_says_how_to_call_it():
    r = subprocess.run(["bash", str(SCRIPT)], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "usage: bash bench/field_scalping_convergence.sh RUNS_DIR" in r.stderr
