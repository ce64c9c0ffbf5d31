"""The commander is an installed package (python/, quadsim-commander), not a directory of the
test suite: the tests import the copy that ``pip install ./python`` (tests/run) put into the
venv's site-packages, and nothing in the repo may shadow it."""

from __future__ import annotations

import ast
import importlib.metadata
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import quadsim_commander

from conftest import REPO

PKG_SRC = REPO / "python" / "quadsim_commander"
PYPROJECT = REPO / "python" / "pyproject.toml"
TESTS = REPO / "tests" / "python"
REINSTALL = "reinstall it: tests/run, or .venv/bin/python -m pip install --no-deps ./python"


def _installed_dir() -> Path:
    return Path(quadsim_commander.__file__).resolve().parent


def test_the_commander_is_imported_from_site_packages_not_the_repo() -> None:
    here = _installed_dir()
    site = {Path(sysconfig.get_paths()[k]).resolve() for k in ("purelib", "platlib")}
    assert here.parent in site, (
        f"quadsim_commander imported from {here}, not from this venv's site-packages {site}: "
        "something on sys.path shadows the installed package"
    )
    assert not (TESTS / "quadsim_commander").exists(), (
        "tests/python/quadsim_commander would shadow the installed package (pytest puts "
        "tests/python on sys.path)"
    )
    assert importlib.metadata.version("quadsim-commander") == "0.1.0"


def test_the_installed_package_is_the_source_in_python() -> None:
    """A stale install (python/ edited, not reinstalled) fails here rather than in a mission."""
    here = _installed_dir()
    src = sorted(p.relative_to(PKG_SRC) for p in PKG_SRC.rglob("*") if p.is_file() and _ours(p))
    inst = sorted(p.relative_to(here) for p in here.rglob("*") if p.is_file() and _ours(p))
    assert src == inst, f"installed files {inst} differ from python/quadsim_commander {src}"
    stale = [str(p) for p in src if (PKG_SRC / p).read_bytes() != (here / p).read_bytes()]
    assert not stale, f"the installed quadsim_commander differs in {stale}: {REINSTALL}"
    assert (here / "py.typed").is_file(), "py.typed (PEP 561) is not installed"


def _ours(p: Path) -> bool:
    return "__pycache__" not in p.parts and p.suffix != ".pyc"


def test_importing_the_package_imports_no_transport() -> None:
    """Backends are imported only when asked for: the package imports without cyclonedds or
    rclpy (each is an extra)."""
    code = (
        "import sys, quadsim_commander; "
        "print(sorted(m for m in ('cyclonedds', 'rclpy') if m in sys.modules))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]", res.stdout


def _pins(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            out[name.split("[")[0].lower()] = version
    return out


def test_pyproject_extras_pin_what_the_suite_runs() -> None:
    meta = tomllib.loads(PYPROJECT.read_text())["project"]
    assert meta["name"] == "quadsim-commander" and meta["version"] == "0.1.0"
    assert meta["requires-python"] == ">=3.10"
    pinned = _pins(TESTS / "requirements.txt") | _pins(TESTS / "requirements-jazzy.txt")
    extras = meta["optional-dependencies"]
    assert set(extras) == {"cyclonedds", "rclpy"}
    for extra, reqs in extras.items():
        for req in reqs:
            name, _, version = req.partition("==")
            name = name.split("[")[0].lower()
            assert version, f"[{extra}] {req} is not pinned"
            assert pinned.get(name) == version, (
                f"[{extra}] pins {name}=={version}, the suite's requirements {pinned.get(name)}"
            )
    assert "ros-jazzy-rclpy" in {r.split("[")[0].split("=")[0] for r in extras["rclpy"]}


def test_no_sys_path_hacks_in_the_suite_or_the_package() -> None:
    """Tests, helpers and examples import the installed package; none edits sys.path."""
    files = sorted(TESTS.rglob("*.py")) + sorted(PKG_SRC.rglob("*.py"))
    bad = []
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and node.attr == "path"
                and isinstance(node.value, ast.Name)
                and node.value.id == "sys"
            ):
                bad.append(f"{f.relative_to(REPO)}:{node.lineno}")
    assert not bad, f"sys.path used in {bad}"
