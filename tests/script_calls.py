"""The calls a bench shell script makes, recorded by a stand-in Python (``PYTHON``): each call's arguments, in
order, so that a test checks a long-run queue's wiring without running it."""
import os
import shlex
import subprocess


def calls(script, tmp_path, *args):
    """Run ``bash script tmp_path/runs *args`` with a stand-in Python; returns one list of arguments per call
    (the script's own path first). The script must exit 0."""
    log = tmp_path / "calls.txt"
    stub = tmp_path / "python"
    stub.write_text(f"#!/bin/sh\nfor a in \"$@\"; do printf '%s\\037' \"$a\"; done >> {shlex.quote(str(log))}\n"
                    f"echo >> {shlex.quote(str(log))}\n")
    stub.chmod(0o755)
    r = subprocess.run(["bash", str(script), str(tmp_path / "runs"), *args], env={**os.environ, "PYTHON": str(stub)},
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return [line.split("\037")[:-1] for line in log.read_text().splitlines()]
