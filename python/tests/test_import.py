"""Dataset.from_file: the importers from Python with the CLI's options give
the CLI's result (to 1e-12) and its error messages."""

from __future__ import annotations

import json

import pytest

import axcal
from test_axcal import FIX, cli, close, sans_provenance

ROBOT = FIX / "example-readings" / "robot.toml"
SEMI_COLUMNS = "pose=Point,joint=Axis,target=SMR,x=X [in],y=Y [in],z=Z [in],q1=A1,q2=A2,q3=A3,q4=A4,q5=A5,q6=A6"

CASES = [
    (
        "sa",
        FIX / "import" / "sa_export_m.txt",
        dict(length_unit="m", poses=FIX / "import" / "joint_log_rad.csv", angle_unit="rad"),
        ["--length-unit", "m", "--poses", str(FIX / "import" / "joint_log_rad.csv"), "--angle-unit", "rad"],
    ),
    (
        "delimited",
        FIX / "import" / "tracker_semicolon_in.csv",
        dict(format="delimited", decimal_comma=True, length_unit="in", columns=dict(kv.split("=", 1) for kv in SEMI_COLUMNS.split(","))),
        ["--format", "delimited", "--decimal-comma", "--length-unit", "in", "--columns", SEMI_COLUMNS],
    ),
    ("native", FIX / "example-readings" / "measurements.csv", dict(format="axcal"), ["--format", "axcal"]),
]


@pytest.mark.parametrize("name,path,kw,args", CASES, ids=[c[0] for c in CASES])
def test_from_file_equals_the_cli(tmp_path, name, path, kw, args):
    out = tmp_path / "r.json"
    cli("identify", "--robot", str(ROBOT), "--measurements", str(path), *args, "--out", str(out), "--quiet")
    robot = axcal.Robot.from_toml(ROBOT)
    data = axcal.Dataset.from_file(path, robot, **kw)
    assert data._source == str(path)
    cal = axcal.identify(robot, data)
    close(sans_provenance(json.loads(cal.to_json())), sans_provenance(json.loads(out.read_text())))


def test_from_file_refuses_as_the_cli(tmp_path):
    robot = axcal.Robot.from_toml(ROBOT)
    semi = FIX / "import" / "tracker_semicolon_in.csv"
    # a closed choice: the CLI refuses it through clap ("invalid value 'xml'
    # for '--format <FORMAT>'; [possible values: ...]"), Python with the
    # library's words; both name the bad word and every allowed one
    for kw, args, words in [
        (dict(format="xml"), ["--format", "xml"], ["'xml'", "axcal", "sa", "delimited"]),
        (dict(angle_unit="grad"), ["--angle-unit", "grad"], ["'grad'", "deg", "rad"]),
    ]:
        p = cli("identify", "--robot", str(ROBOT), "--measurements", str(semi), *args, "--out", str(tmp_path / "r.json"), ok=False)
        assert p.returncode == 2, p.stderr
        with pytest.raises(axcal.OptionsError) as e:
            axcal.Dataset.from_file(semi, robot, **kw)
        for w in words:
            assert w in p.stderr and w in str(e.value), (w, str(e.value), p.stderr)
    # a refusal of the file: the same line from both
    for kw, args, exc in [
        (dict(format="delimited", columns="pose=Point"), ["--format", "delimited", "--columns", "pose=Point"], axcal.InputError),
    ]:
        p = cli("identify", "--robot", str(ROBOT), "--measurements", str(semi), *args, "--out", str(tmp_path / "r.json"), ok=False)
        assert p.returncode == 2, p.stderr
        with pytest.raises(exc) as e:
            axcal.Dataset.from_file(semi, robot, **kw)
        assert str(e.value) in p.stderr, (str(e.value), p.stderr)
