"""Packaging: every subpackage and asset ships in the wheel."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")


def test_every_subpackage_is_listed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(config["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "mjosc").rglob("__init__.py")
    }
    missing = found - listed
    assert not missing, f"add {sorted(missing)} to [tool.setuptools] packages in pyproject.toml"
    assert "mjosc.assets" in listed


def test_the_lazy_packages_list_their_public_names_not_the_helper():
    import mjosc
    import mjosc.render

    for package, public in ((mjosc, "simulate"), (mjosc.render, "render_run")):
        names = dir(package)
        assert public in names and "lazy_exports" not in names


def test_installed_package_has_commands_and_assets(tmp_path):
    """The installed distribution (not a checkout that ``python -m pytest`` puts first on sys.path)
    ships the commands and every robot's assets."""
    import subprocess
    from importlib import metadata

    try:
        metadata.distribution("mjosc")
    except metadata.PackageNotFoundError:
        pytest.skip("mjosc is not installed in this environment (pip install '.[test]')")
    probe = (
        "from importlib import resources\n"
        "import mjosc.cli.simulate\n"  # shipped, not only in a checkout
        "assets = resources.files('mjosc.assets')\n"
        "print('\\n'.join(f'{d.name}/{p.name}' for d in assets.iterdir() if d.is_dir() for p in d.iterdir()))\n")
    # -P and a neutral working directory: import what is installed
    found = subprocess.run([sys.executable, "-P", "-c", probe], cwd=tmp_path, capture_output=True, text=True,
                           timeout=120)
    assert found.returncode == 0, found.stderr
    names = set(found.stdout.split())
    for robot in ("rolling_disk", "diffdrive", "car"):
        assert {f"{robot}/{robot}.xml", f"{robot}/scene.xml", f"{robot}/README.md"} <= names
    assert "common/floor.xml" in names


def _config():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_requires_python_matches_mujoco():
    """mujoco 4.0.1 ships wheels for CPython >= 3.11 only; mjosc must not promise 3.10."""
    from packaging.specifiers import SpecifierSet

    project = _config()["project"]
    spec = SpecifierSet(project["requires-python"])
    assert "3.10.14" not in spec and "3.11.0" in spec and "3.13.1" in spec
    assert any(d.replace(" ", "").startswith("mujoco>=4.0.1") for d in project["dependencies"])
    assert sys.version_info >= (3, 11)


def test_license_citation_and_typing_marker_ship():
    project = _config()["project"]
    assert project["license"] == "MIT" and "MIT License" in (ROOT / "LICENSE").read_text()
    assert project["license-files"] == ["LICENSE"] and project["authors"]
    assert "Typing :: Typed" in project["classifiers"]
    assert (ROOT / "mjosc" / "py.typed").is_file()
    assert "py.typed" in _config()["tool"]["setuptools"]["package-data"]["mjosc"]
    citation = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in citation and "Zuyev" in citation and "SIAM Journal on Control and Optimization" in citation


def test_the_default_ppo_policy_is_package_data_and_the_video_extra_exists():
    from mjosc.controllers.ppo import DEFAULT_POLICY

    config = _config()
    assert DEFAULT_POLICY.is_absolute() and DEFAULT_POLICY.is_file()
    assert DEFAULT_POLICY.name in config["tool"]["setuptools"]["package-data"]["mjosc.controllers"]
    assert any(d.startswith("moviepy") for d in config["project"]["optional-dependencies"]["video"])
