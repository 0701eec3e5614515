"""`pip install .` (not editable) gives a program that finds its configs and profiles, and editing
commands write the user's copy (FAS_CONTROL_CONFIGS), never the install tree."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fas_control import paths

REPO = Path(__file__).resolve().parent.parent


SKIP = shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "test-output", "out", "__pycache__")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a clean copy of the tree (a stale build/ folder would leak old files in)."""
    out, source = tmp_path_factory.mktemp("wheel"), tmp_path_factory.mktemp("src") / "fas-control"
    shutil.copytree(REPO, source, ignore=SKIP)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(source)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (found,) = out.glob("fas_control-*.whl")
    return found


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """The wheel's files unpacked as site-packages would hold them (dependencies from this venv)."""
    target = tmp_path_factory.mktemp("site")
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(target)
    return target


def run_installed(installed: Path, code: str, tmp_path: Path, **env) -> str:
    environment = {**os.environ, "PYTHONPATH": str(installed), "FAS_CONTROL_CONFIGS": str(tmp_path / "user"), **env}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=environment, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_the_wheel_ships_configs_and_profiles(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {str(p.relative_to(REPO / "configs")) for p in (REPO / "configs").rglob("*.toml")}
    assert {f"fas_control/configs/{p}" for p in shipped} <= names
    assert "fas_control/configs/rigs/default.toml" in names
    assert {f"fas_control/devices/profiles/{p.name}" for p in (REPO / "devices" / "profiles").glob("*.toml")} <= names


def test_the_wheel_installs_only_fas_control(wheel):
    """No top-level `devices` or `sim` package to collide with anything else of that name."""
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"fas_control"}


def test_an_installed_copy_finds_its_rig_library_and_profiles(installed, tmp_path):
    out = run_installed(installed, """
import fas_control
from fas_control.devices import profiles
from fas_control.paths import shipped_configs, config_path
from fas_control.model import load_face
print(fas_control.__file__)
print(shipped_configs())
print(len(profiles.list_profiles()))
face, rig = load_face("default", resolution=2000)
print(len(rig.muscles) if hasattr(rig, "muscles") else "rig")
""", tmp_path)
    module, shipped, n_profiles, _ = out.splitlines()
    assert module.startswith(str(installed)) and shipped == str(installed / "fas_control" / "configs")
    assert int(n_profiles) == len(list((REPO / "devices" / "profiles").glob("*.toml")))


def test_au_set_in_an_installed_copy_writes_the_users_copy(installed, tmp_path):
    shipped = installed / "fas_control" / "configs" / "au" / "default.toml"
    before = shipped.read_text()
    out = run_installed(installed, """
from fas_control.cli import main
raise SystemExit(main(["au", "set", "12", "zygomatic_major_left=1.1", "zygomatic_major_right=1.1"]))
""", tmp_path)
    assert shipped.read_text() == before  # the install tree is untouched
    user = tmp_path / "user" / "au" / "default.toml"
    assert user.exists() and user.read_text() != before and str(user) in out
    # and the next read picks the user's copy
    again = run_installed(installed, "from fas_control.paths import config_path; print(config_path('au', 'default.toml'))",
                          tmp_path)
    assert again.strip() == str(user)


def test_learn_into_a_shipped_mapping_of_the_install_tree_writes_the_users_copy(installed, tmp_path):
    shipped = installed / "fas_control" / "configs" / "mappings" / "demo.toml"
    before = shipped.read_text()
    proc = subprocess.run(
        [sys.executable, "-c", "from fas_control.cli import main; raise SystemExit(main(['learn', '--device', "
         "'sim:midi?transport=inproc&script=sweep', '--mapping', %r, '--target', 'AU12', '--timeout', '10']))"
         % str(shipped)],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(installed), "FAS_CONTROL_CONFIGS": str(tmp_path / "user")})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert shipped.read_text() == before
    assert "AU12" in (tmp_path / "user" / "mappings" / "demo.toml").read_text()
    assert "writing your copy" in proc.stderr


def test_user_folder_is_read_first_and_defaults_to_xdg(tmp_path, monkeypatch):
    monkeypatch.delenv("FAS_CONTROL_CONFIGS", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert paths.user_configs() == tmp_path / "xdg" / "fas-control"
    assert paths.config_path("emotions.toml") == paths.shipped_configs() / "emotions.toml"
    monkeypatch.setenv("FAS_CONTROL_CONFIGS", str(tmp_path / "mine"))
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "emotions.toml").write_text("")
    assert paths.config_path("emotions.toml") == tmp_path / "mine" / "emotions.toml"
    assert paths.config_path("rigs", "default.toml") == paths.shipped_configs() / "rigs" / "default.toml"


def test_au_set_by_default_in_a_checkout_writes_the_users_copy(tmp_path, monkeypatch, capsys):
    from fas_control.cli import main

    monkeypatch.setenv("FAS_CONTROL_CONFIGS", str(tmp_path / "mine"))
    shipped = REPO / "configs" / "au" / "default.toml"
    before = shipped.read_text()
    assert main(["au", "set", "12", "zygomatic_major_left=1.2"]) == 0
    assert shipped.read_text() == before
    assert (tmp_path / "mine" / "au" / "default.toml").read_text() != before
    assert "writing your copy" in capsys.readouterr().err
