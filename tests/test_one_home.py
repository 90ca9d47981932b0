"""One home per concept (issue 46): the hull transform once, requests as objects, library errors in
the library's field names with the CLI's flags mapped on top."""

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from sim.cli_flags import CLI_FLAGS, cli_message
from sim.errors import InputError, field_error
from sim.frames import body_to_ned, hull_polygons, to_body, to_ned

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "planner_service", "analytics", "dock")
CLI_MODULES = {"cli.py", "traffic_cli.py", "sysid_cli.py", "client.py", "simulate.py"}


def _sources(packages=PACKAGES, skip=()):
    for pkg in packages:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if "_pb2" not in path.name and path.name not in skip:
                yield path, path.read_text()


def test_body_to_ned_is_the_rotation_for_one_pose_many_poses_and_symbols():
    import casadi as ca

    body = np.array([[2.0, -1.0], [2.0, 1.0], [-2.0, 1.0]])
    psi = 0.7
    rot = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    n, e = body_to_ned(body, 10.0, -5.0, psi)
    np.testing.assert_allclose(np.c_[n, e], body @ rot.T + [10.0, -5.0], atol=1e-12)
    nk, ek = body_to_ned(body, np.array([10.0, 0.0]), np.array([-5.0, 1.0]), np.array([psi, 0.0]))
    assert nk.shape == (2, 3)
    np.testing.assert_allclose(nk[0], n), np.testing.assert_allclose(ek[1], body[:, 1] + 1.0)
    sym = ca.SX.sym("h")
    ns, es = body_to_ned(body, 10.0, -5.0, sym)
    f = ca.Function("f", [sym], [ca.vertcat(*ns, *es)])
    np.testing.assert_allclose(np.array(f(psi)).ravel(), np.r_[n, e], atol=1e-12)
    assert hull_polygons(body, nk[:, 0] * 0, ek[:, 0] * 0, np.zeros(2)).shape == (2,)
    np.testing.assert_allclose(to_ned(*to_body(3.0, -4.0, psi), psi), (3.0, -4.0), atol=1e-12)


def test_the_hull_transform_is_written_once():
    """`north + c * bx - s * by` (a body point placed at a pose) lives in sim/frames.py only."""
    placed = re.compile(r"\+ c \* [\w\[\]:, ]+ - s \* [\w\[\]:, ]+")
    found = [f"{p.relative_to(ROOT)}:{i + 1}" for p, text in _sources(skip={"frames.py"})
             for i, line in enumerate(text.splitlines()) if placed.search(line)]  # fmt: skip
    assert not found, found


def _is_typer_command(fn: ast.FunctionDef) -> bool:
    """A Typer command declares its options as typer.Option/typer.Argument defaults."""
    defaults = fn.args.defaults + [d for d in fn.args.kw_defaults if d is not None]
    return any(isinstance(d, ast.Call) and ast.unparse(d.func).startswith("typer.") for d in defaults)


def test_no_library_function_takes_more_than_ten_parameters():
    long = []
    for path, text in _sources():
        for fn in ast.walk(ast.parse(text)):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _is_typer_command(fn):
                a = fn.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
                n = len(names) - (names[:1] in (["self"], ["cls"]))
                if n > 10:
                    long.append(f"{path.relative_to(ROOT)}:{fn.lineno} {fn.name} ({n})")
    assert not long, long


def _message_start(call: ast.Call) -> str:
    if not call.args:
        return ""
    first = call.args[0]
    if isinstance(first, ast.Constant) and isinstance(first.value, str):
        return first.value
    if isinstance(first, ast.JoinedStr) and first.values and isinstance(first.values[0], ast.Constant):
        return str(first.values[0].value)
    return ""


def test_library_errors_name_fields_not_command_line_flags():
    """sim, planner_service and analytics raise InputError in their own field names (a gRPC client
    sees them); only the command modules speak in flags."""
    flagged = []
    for path, text in _sources(("sim", "planner_service", "analytics"), skip=CLI_MODULES):
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Call) and ast.unparse(node.func) in ("InputError", "field_error"):
                parts = [_message_start(node)] + [ast.unparse(a) for a in node.args[1:]]
                if any(re.search(r"(^|\s|')--[a-z]", p) for p in parts):
                    flagged.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not flagged, flagged


def test_the_cli_says_the_flag_for_each_field_an_error_names():
    assert cli_message(field_error("hold_s", "4000: must be in [0, 3600] s")) == "--hold 4000: must be in [0, 3600] s"
    both = InputError("from_berth and to_berth are both 'a'", ("from_berth", "to_berth"))
    assert cli_message(both) == "--from-berth and --to-berth are both 'a'"
    assert cli_message(InputError("hold_s is a word here, not a field")) == "hold_s is a word here, not a field"
    assert all(flag.startswith("--") for flag in CLI_FLAGS.values())


def test_a_library_error_reaches_the_user_as_its_flag(run_cli, tmp_path):
    """The berth's contact speed: `contact_speed_mps` in the library, `--contact-speed` on the command line."""
    from sim.berth import BerthConfig

    with pytest.raises(InputError, match=r"^contact_speed_mps 5: must be in"):
        BerthConfig(contact_speed_mps=5.0).validate()
    code, _, err = run_cli("plan", "--scenario", "s3-crossing-boat", "--safety-radius", "300", "-o", tmp_path / "p.json")
    assert code == 2 and "--safety-radius 300" in err and "safety_radius_m" not in err, err


def test_every_package_folder_is_in_the_wheel():
    """A new subpackage (sim/traffic/) must be listed in pyproject.toml, or the wheel lacks it."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for pkg in PACKAGES for p in (ROOT / pkg).rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
