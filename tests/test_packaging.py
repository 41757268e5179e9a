"""An installed wheel works from anywhere: robots/ and specs/ travel inside it.

Builds the wheel from a copy of the sources (so the repository gets no build/ or
egg-info), installs it without dependencies into a fresh virtual environment whose
dependencies come from this one (a path entry, not a site directory: this environment's
editable dedsctl is invisible there), and runs the installed ``dedsctl`` from an
unrelated directory.  Costs ~30-60 s (a venv with pip, a wheel build, three commands).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("pkg")
    src = tmp / "src"
    src.mkdir()
    for name in ("dedsctl", "robots", "specs"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / name, src / name)
    wheels = tmp / "wheels"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(wheels),
            str(src),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    wheel = next(wheels.glob("dedsctl-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "dedsctl/robots/quadruped/robot.yaml" in names and "dedsctl/specs/quadruped.yaml" in names
    assert "dedsctl/robots/quadruped/quadruped.urdf" in names
    for part in ("__init__", "body", "laws"):
        assert f"dedsctl/robots/quadruped/{part}.py" in names  # the quadruped is a package too
    for part in ("__init__", "session", "laws", "body", "experimenter", "world", "sensors", "settings"):
        assert f"dedsctl/robots/dexter/{part}.py" in names  # Dexter is a package of several modules
    env = tmp / "venv"
    venv.EnvBuilder(with_pip=True).create(env)
    py = env / "bin" / "python"
    subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    (Path(site) / "dedsctl_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return env


def _run(env: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(env / "bin" / "dedsctl"), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_installed_wheel_simulates_and_synthesizes_from_anywhere(installed, tmp_path):
    where = subprocess.run(
        [str(installed / "bin" / "python"), "-c", "import dedsctl; print(dedsctl.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert str(installed) in where and str(ROOT) not in where  # the wheel's copy, not this checkout
    sim = _run(installed, tmp_path, "simulate", "--robot", "quadruped", "--steps", "3", "--json")
    assert sim.returncode == 0, sim.stderr
    rows = [json.loads(line) for line in sim.stdout.splitlines()]
    assert len(rows) == 4 and rows[-1]["summary"] and rows[-1]["safety_violations"] == 0
    syn = _run(installed, tmp_path, "synthesize", "quadruped", "--json")
    assert syn.returncode == 0, syn.stderr
    figures = json.loads(syn.stdout)
    assert (figures["controllers"], figures["concurrent_controllers"], figures["safe_controllers"]) == (
        13,
        1885,
        157,
    )
    assert (figures["admissible_states"], figures["transitions"]) == (16, 5648)


def test_installed_wheel_takes_a_robot_by_path(installed, tmp_path):
    robot = ROOT / "robots" / "quadruped"
    sim = _run(installed, tmp_path, "simulate", "--robot", str(robot), "--steps", "1", "--json")
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout.splitlines()[-1])["steps"] == 1


def test_installed_wheel_runs_an_episode_of_the_dexter_package(installed, tmp_path):
    """Dexter's modules travel as the package dedsctl.robots.dexter and import each other from the wheel."""
    spec = ROOT / "specs" / "dexter-stage1.yaml"
    sim = _run(
        installed,
        tmp_path,
        *("simulate", "--robot", "dexter", "--spec", str(spec), "--policy", "random"),
        *("--episodes", "1", "--json"),
    )
    assert sim.returncode == 0, sim.stderr
    summary = json.loads(sim.stdout.splitlines()[-1])
    assert summary["summary"] and summary["episodes"] == 1 and summary["safety_violations"] == 0
