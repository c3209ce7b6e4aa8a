"""The Hydra configs are one tree, ``conf/`` at the top of the repository: a clone composes it
in place, a wheel carries it as ``harv_torchrl/conf`` (``pyproject.toml``), and
:func:`harv_torchrl.find_conf` picks whichever the package has around it."""

from __future__ import annotations

import fnmatch
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from setuptools import find_packages

import harv_torchrl
from harv_torchrl import CONF_DIR, find_conf

PACKAGE = Path(harv_torchrl.__file__).resolve().parent
ROOT = PACKAGE.parent
in_clone = pytest.mark.skipif(
    not (ROOT / "pyproject.toml").is_file(), reason="needs the repository, not an installed wheel"
)


def _touch(path: Path, text: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_a_clone_uses_its_top_level_conf(tmp_path):
    _touch(tmp_path / "pyproject.toml")
    _touch(tmp_path / "conf" / "config.yaml")
    _touch(tmp_path / "harv_torchrl" / "conf" / "config.yaml")  # a stale copy is not read
    assert find_conf(tmp_path / "harv_torchrl") == tmp_path / "conf"


def test_a_wheel_uses_the_copy_inside_the_package(tmp_path):
    site = tmp_path / "site-packages"
    _touch(site / "harv_torchrl" / "conf" / "config.yaml")
    _touch(site / "conf" / "config.yaml")  # another distribution's top-level conf/: not ours
    assert find_conf(site / "harv_torchrl") == site / "harv_torchrl" / "conf"


def test_without_either_it_names_the_wheel_path(tmp_path):
    _touch(tmp_path / "pyproject.toml")  # a clone whose conf/ is missing
    assert find_conf(tmp_path / "harv_torchrl") == tmp_path / "harv_torchrl" / "conf"


@in_clone
def test_this_clone_composes_train_py_from_the_top_level_conf():
    assert CONF_DIR == ROOT / "conf"
    assert not (PACKAGE / "conf").exists()  # one tree of YAML, not a second copy
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["reward=pbrs", "net=256x128"])
    assert list(cfg.net.hidden) == [256, 128] and cfg.reward.name == "pbrs"


@in_clone
def test_pyproject_ships_every_package_and_every_config():
    tomllib = pytest.importorskip("tomllib")
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set(find_packages(str(ROOT), include=["harv_torchrl", "harv_torchrl.*"]))
    assert set(setup["packages"]) == found | {"harv_torchrl.conf"}
    assert setup["package-dir"] == {"harv_torchrl.conf": "conf"}
    globs = setup["package-data"]["harv_torchrl.conf"]
    yaml = [p.relative_to(ROOT / "conf").as_posix() for p in (ROOT / "conf").rglob("*.yaml")]
    assert len(yaml) > 20 and "config.yaml" in yaml and "net/256x128.yaml" in yaml
    missed = [f for f in yaml if not any(fnmatch.fnmatch(f, g) for g in globs)]
    assert not missed, missed
    assert not [p for p in (ROOT / "conf").rglob("*") if p.is_file() and p.suffix != ".yaml"]


@pytest.mark.slow
@in_clone
def test_a_built_wheel_finds_and_composes_its_configs(tmp_path):
    """Build the wheel, install it (no dependencies) into a directory of its own and compose
    from it in a process started outside the clone."""
    pip = [sys.executable, "-m", "pip"]
    build = subprocess.run(
        [*pip, "wheel", str(ROOT), "-w", str(tmp_path / "wheel"), "--no-deps", "-q"],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = (tmp_path / "wheel").glob("harv_torchrl-*.whl")
    site = tmp_path / "site"
    install = subprocess.run(
        [*pip, "install", "--no-deps", "--target", str(site), str(wheel), "-q"],
        capture_output=True,
        text=True,
    )
    assert install.returncode == 0, install.stderr[-2000:]
    probe = (
        "import harv_torchrl, hydra\n"
        "from harv_torchrl import CONF_DIR\n"
        "with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base='1.3'):\n"
        "    cfg = hydra.compose(config_name='config', overrides=['reward=pbrs', 'net=256x128'])\n"
        "print(harv_torchrl.__file__, CONF_DIR, list(cfg.net.hidden), cfg.reward.name)\n"
    )
    env = os.environ | {"PYTHONPATH": str(site)}
    run = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr[-2000:]
    file, conf, *rest = run.stdout.split(maxsplit=2)
    assert Path(file) == site / "harv_torchrl" / "__init__.py"
    assert Path(conf) == site / "harv_torchrl" / "conf"
    assert rest == ["[256, 128] pbrs\n"]
    shipped = {p.relative_to(Path(conf)) for p in Path(conf).rglob("*.yaml")}
    assert shipped == {p.relative_to(ROOT / "conf") for p in (ROOT / "conf").rglob("*.yaml")}
