"""Non-finite or absurd numbers in options and files: exit 2 with one line naming them, never an
internal error or a silent exit 0 (issue 35). One table over the class."""

from __future__ import annotations

import json

import pytest

from planner_service import DEFAULT_MAP, REPO_ROOT

GEOJSON = REPO_ROOT / "tests" / "data" / "external" / "maps" / "trondheim_harbour_polygons_psbmpc.geojson"


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    from dock.cli import main

    path = tmp_path_factory.mktemp("absurd") / "s1.traj.json"
    assert main(["plan", "--scenario", "s1", "-o", str(path)]) == 0
    return path


def _edited(plan_file, tmp_path, name, edit):
    doc = json.loads(plan_file.read_text())
    edit(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _nan_origin_map(tmp_path):
    doc = json.loads(DEFAULT_MAP.read_text())
    doc["frame"]["origin"]["lat"] = float("nan")
    path = tmp_path / "nan-origin.json"
    path.write_text(json.dumps(doc))
    return path


def _cases(tmp_path, plan_file):
    huge = _edited(
        plan_file, tmp_path, "huge.traj.json", lambda d: d["inputs"][3]["thrusters"][0].update(fx=1e9)
    )
    three = _edited(
        plan_file, tmp_path, "three.traj.json",
        lambda d: [i["thrusters"].append({"fx": 1.0, "fy": 0.0}) for i in d["inputs"]],
    )  # fmt: skip
    out = str(tmp_path / "out.x")
    return [
        (
            [
                "plan",
                "--map",
                str(_nan_origin_map(tmp_path)),
                "--start=-452,-334,48.5",
                "--goal=-420.15,-329.34,-45",
                "-o",
                out,
            ],
            "frame.origin",
        ),  # fmt: skip
        (["map", "import", str(GEOJSON), "-o", out, "--crop=nan,1,2,3"], "--crop"),
        (["map", "show", "-o", str(tmp_path / "m.png"), "--around=nan,1", "--radius", "5"], "--around"),
        (["map", "show", "-o", str(tmp_path / "m.png"), "--around=1,1", "--radius", "inf"], "--radius"),
        (["plan", "--scenario", "s1", "--max-time", "1", "-o", out], "max_time_s=1"),
        (["simulate", str(huge), "-o", out, "--allow-unsafe"], "1e+09 N"),
        (["simulate", str(three), "-o", out, "--allow-unsafe"], "for 3 thrusters"),
        (["plan", "--scenario", "s1", "--depart", "1e300", "-o", out], "--depart"),
    ]


@pytest.mark.parametrize("k", range(8))
def test_an_absurd_number_exits_2_in_one_line(run_cli, tmp_path, plan_file, k):
    args, message = _cases(tmp_path, plan_file)[k]
    code, out, err = run_cli(*args)
    assert code == 2, (args, err)
    assert len(err.strip().splitlines()) == 1 and message in err, (args, err)
    assert not (tmp_path / "out.x").exists() and not (tmp_path / "m.png").exists()
