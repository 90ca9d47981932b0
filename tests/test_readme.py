"""The README's two Quickstart commands work on a fresh clone (slow: real pip installs); the test
command installs and collects the whole suite there (CI runs it for real)."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from planner_service import REPO_ROOT

README = REPO_ROOT / "README.md"


def quickstart_commands() -> list[str]:
    text = README.read_text()
    section = text.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    return [m.strip() for m in re.findall(r"^ {7}(\S.*)$", section, flags=re.M)]


def test_readme_has_two_commands_and_ci_runs_the_second_verbatim():
    cmds = quickstart_commands()
    assert len(cmds) == 2
    assert cmds[1] in (REPO_ROOT / ".ci" / "run").read_text().splitlines()


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("DOCK_README_TEST") == "inner", reason="already inside the README test")
def test_quickstart_on_a_fresh_clone(tmp_path):
    if not (REPO_ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO_ROOT), str(clone)], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    env["PATH"] = ":".join(p for p in env.get("PATH", "").split(":") if ".venv" not in p)
    env["DOCK_README_TEST"] = "inner"
    main_job, tests = quickstart_commands()
    run = subprocess.run(["bash", "-c", main_job], cwd=clone, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for name in ("s1", "s2", "s3"):
        assert (clone / "out" / f"{name}.traj.json").exists()
    # the test command itself, collecting the suite without running it a second time: CI is this
    # command on a fresh clone already (.ci/run); here it must install and find every test
    env["PYTEST_ADDOPTS"] = "--collect-only -n 0"
    run = subprocess.run(["bash", "-c", tests], cwd=clone, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    collected = re.search(r"(\d+) tests? collected", run.stdout)
    assert collected and int(collected.group(1)) > 400, run.stdout[-3000:]


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("DOCK_README_TEST") == "inner", reason="already inside the README test")
def test_the_tool_works_from_a_wheel_in_an_empty_folder(tmp_path):
    """pip wheel, a fresh venv, and `dock demo` from an empty folder: the bundled maps and scenarios
    ship inside the package (planner_service/bundled), nothing is read from the repository."""
    import sys

    wheels, venv, empty = tmp_path / "wheels", tmp_path / "venv", tmp_path / "empty"
    empty.mkdir()
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(REPO_ROOT)],
        check=True,
        capture_output=True,
    )
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    wheel = next(wheels.glob("ferry_dock-*.whl"))
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", str(wheel)], check=True, capture_output=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}

    def dock(*args: str) -> subprocess.CompletedProcess:
        """The installed `dock`, run in the empty folder."""
        return subprocess.run(
            [str(venv / "bin" / "dock"), *args], cwd=empty, env=env, capture_output=True, text=True
        )

    run = dock("demo", "--out", "out", "--scenario", "s1")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert (empty / "out" / "s1.traj.json").exists() and (empty / "out" / "s1.mcap").exists()
    info = dock("map", "info", "--json")
    assert info.returncode == 0 and '"polygons": 53' in info.stdout
    assert str(REPO_ROOT) not in info.stdout
    plan = dock("plan", "--scenario", "s2", "-o", "s2.traj.json")
    assert plan.returncode == 0 and (empty / "s2.traj.json").exists(), plan.stderr[-3000:]


def test_every_design_reference_points_to_a_section_of_docs_design():
    """Code and docs cite the contracts as "docs/design.md §N": the file is in the repository and
    has each section cited; nothing cites a design document outside it."""
    import subprocess as sp

    design = (REPO_ROOT / "docs" / "design.md").read_text()
    sections = set(re.findall(r"^## (\d+b?)\. ", design, flags=re.M))
    files = sp.run(["git", "ls-files"], cwd=REPO_ROOT, capture_output=True, text=True).stdout.split()
    if not files:
        pytest.skip("not a git checkout")
    cited = {}
    for name in files:
        if name.endswith((".py", ".md", ".toml", ".proto")) and not name.startswith("benchmarks/RESULTS"):
            text = (REPO_ROOT / name).read_text()
            assert not re.search(r"\bDESIGN(\.md)? §", text), f"{name} cites a design document outside the repo"
            for section in re.findall(r"docs/design\.md §(\d+b?)", text):
                cited.setdefault(section, name)
    assert cited and set(cited) <= sections, {s: f for s, f in cited.items() if s not in sections}
