"""The wheel's ``axcal`` console command (pyproject ``[project.scripts]``):
the same CLI as the Rust binary ($AXCAL_BIN), same outputs, messages and
exit status."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "fixtures"
BIN = Path(os.environ.get("AXCAL_BIN", ROOT / "target" / "release" / "axcal"))


def console() -> str:
    """The installed console script: beside the interpreter (a venv's bin/)."""
    here = Path(sys.executable).parent / ("axcal.exe" if os.name == "nt" else "axcal")
    found = str(here) if here.exists() else shutil.which("axcal")
    assert found and Path(found).resolve() != BIN.resolve(), "the wheel's axcal console command is not installed"
    return found


def run(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def test_console_command_is_the_cli():
    c = console()
    v = run([c, "--version"])
    assert v.returncode == 0 and v.stdout == run([str(BIN), "--version"]).stdout


def test_console_identify_writes_the_binarys_result(tmp_path):
    args = ["identify", "--robot", str(FIX / "example/robot.toml"), "--measurements", str(FIX / "example/measurements.csv")]
    a, b = tmp_path / "py.json", tmp_path / "bin.json"
    pa = run([console(), *args, "--out", str(a)])
    pb = run([str(BIN), *args, "--out", str(b)])
    assert pa.returncode == 0 == pb.returncode, pa.stderr
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    # The run's own record differs (seconds, the output path in argv); argv[0] is "axcal".
    assert ja["provenance"]["argv"][0] == "axcal" and ja["provenance"]["argv"][1:-1] == jb["provenance"]["argv"][1:-1]
    for j in (ja, jb):
        j.pop("provenance")
    assert ja == jb
    assert pa.stdout.replace(str(a), "OUT") == pb.stdout.replace(str(b), "OUT")


def test_console_usage_and_input_errors_match_the_binary():
    for args in (["identify", "--robot", "x.toml"], ["identfy"], ["identify", "--robot", str(FIX / "example/measurements.csv"), "--measurements", str(FIX / "example/robot.toml"), "--out", "/tmp/never.json"]):
        pa, pb = run([console(), *args]), run([str(BIN), *args])
        assert pa.returncode == pb.returncode == 2
        assert pa.stderr == pb.stderr and len(pa.stderr.strip().splitlines()) == 1
