"""Packaging: the LICENSE matches pyproject's MIT, the wheel carries py.typed, the LICENSE
and the project URLs, and ``tetherperch --version`` names the installed version."""

from __future__ import annotations

import email.parser
import importlib.metadata
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PROJECT = PYPROJECT["project"]


def test_license_file_is_the_mit_license_pyproject_declares():
    assert PROJECT["license"] == "MIT"
    assert PROJECT["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.splitlines()[0] == "MIT License"
    assert "Copyright (c) 2026 the tetherperch authors" in text
    # the MIT grant and its warranty disclaimer, as the OSI text words them
    assert "Permission is hereby granted, free of charge, to any person obtaining a copy" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in text


def test_no_made_up_project_urls():
    """No public home exists yet: no URL at all rather than one that sends users nowhere."""
    urls = PROJECT.get("urls", {})
    assert not any("example." in u for u in urls.values())


def test_version_option_prints_the_installed_version():
    r = run_cli("--version")
    assert r.code == 0, r.stderr
    assert r.stdout.strip() == f"tetherperch {PROJECT['version']}"
    assert importlib.metadata.version("tetherperch") == PROJECT["version"]


def test_console_script_version():
    script = Path(sys.executable).with_name("tetherperch")
    if not script.exists():
        pytest.skip(f"no console script beside {sys.executable}")
    proc = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"tetherperch {PROJECT['version']}"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    """A wheel built from a copy of the project's packaging files and src/ (no build
    isolation: the dev extra brings setuptools >= 77; nothing is written in the checkout)."""
    import setuptools

    if int(setuptools.__version__.split(".")[0]) < 77:
        pytest.skip(f"setuptools {setuptools.__version__}: the build needs >= 77 (dev extra)")
    src = tmp_path_factory.mktemp("project")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(
        ROOT / "src" / "tetherperch",
        src / "src" / "tetherperch",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
    )
    dist = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    proc = subprocess.run(
        [*cmd, "-w", str(dist), str(src)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    (path,) = dist.glob("tetherperch-*.whl")
    return zipfile.ZipFile(path)


def test_wheel_carries_py_typed_license_and_data(wheel):
    names = set(wheel.namelist())
    assert "tetherperch/py.typed" in names
    info = f"tetherperch-{PROJECT['version']}.dist-info"
    assert wheel.read(f"{info}/licenses/LICENSE") == (ROOT / "LICENSE").read_bytes()
    for data in ("presets/paper.toml", "policies/flip_sac.safetensors", "policies/flip_sac.md"):
        assert f"tetherperch/{data}" in names, data


def test_wheel_metadata_names_the_license_and_the_urls_declared(wheel):
    info = f"tetherperch-{PROJECT['version']}.dist-info"
    meta = email.parser.Parser().parsestr(wheel.read(f"{info}/METADATA").decode())
    assert meta["License-Expression"] == "MIT"
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL") or [])
    assert urls == PROJECT.get("urls", {})
    entry = wheel.read(f"{info}/entry_points.txt").decode()
    assert "tetherperch = tetherperch.cli:main" in entry


def test_readme_is_a_front_page():
    import re

    from tetherperch.cli import COMMANDS

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    # the table of commands names every command of the CLI, with its help line
    for name, help_ in COMMANDS.items():
        assert f"| `tetherperch {name}` | {help_} |" in text, name
    # the quickstart is the two commands
    quick = text.split("## Quickstart", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    assert [line.split()[:2] for line in quick.splitlines()] == [["make", "demo"], ["make", "test"]]
    # every relative link and the picture point at files that exist
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert "docs/fig3_geometry.png" in links
    for link in links:
        if "://" not in link:
            assert (ROOT / link).is_file(), link
