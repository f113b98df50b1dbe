"""The deploy profiles ship with the package, where :mod:`common.config` looks for them.

A non-editable ``pip install`` has only what setuptools' ``build_py`` puts in the wheel. These
tests ask setuptools for that file list (from ``pyproject.toml``, without building: about a
quarter of a second) instead of building a wheel.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

import common
from common import config
from common.config import ConfigError, read_profile

ROOT = Path(__file__).resolve().parents[3]
PROFILES = sorted(p.stem for p in (ROOT / "deploy").glob("*.yaml"))


@pytest.fixture(scope="module")
def wheel_files() -> set[str]:
    """Every file ``build_py`` would put in the wheel, relative to the wheel's root."""
    from setuptools.config.pyprojecttoml import apply_configuration
    from setuptools.dist import Distribution

    here = os.getcwd()
    os.chdir(ROOT)  # pyproject.toml's package discovery is relative to the project directory
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dist = Distribution({"script_name": "setup.py"})
            apply_configuration(dist, "pyproject.toml")
            build = dist.get_command_obj("build_py")
            build.build_lib = "/wheel"
            build.ensure_finalized()
            outputs = build.get_outputs(include_bytecode=False)
    finally:
        os.chdir(here)
    return {Path(os.path.relpath(out, "/wheel")).as_posix() for out in outputs}


def test_the_repository_has_the_four_profiles() -> None:
    assert {"local", "robot", "edge", "test"} <= set(PROFILES)


def test_the_wheel_ships_every_profile_where_common_config_looks_for_it(wheel_files: set[str]) -> None:
    assert "common/config.py" in wheel_files
    # DEPLOY_DIR relative to the folder holding the ``common`` package: the same in a checkout,
    # an editable install and site-packages.
    where = Path(os.path.relpath(config.DEPLOY_DIR, Path(common.__file__).resolve().parent.parent)).as_posix()
    missing = [p for p in PROFILES if f"{where}/{p}.yaml" not in wheel_files]
    assert not missing, f"profiles not in the wheel under {where}/: {missing}"


def test_the_wheel_ships_the_systemd_units_and_the_env_example(wheel_files: set[str]) -> None:
    for name in ("brian-robot.service", "brian-edge.service", "brian-router.service", "brian.env.example",
                 "brian.logrotate"):
        assert f"deploy/systemd/{name}" in wheel_files


def test_an_unknown_profile_names_the_profiles_there_are() -> None:
    with pytest.raises(ConfigError) as info:
        read_profile("robto")
    text = str(info.value)
    assert "robto.yaml" in text
    for name in ("local", "robot", "edge"):
        assert name in text
