"""Packaging glue pyproject.toml cannot say: the top-level `configs/` folder ships in the wheel as the
package data `fas_control/configs/` (read through importlib.resources, fas_control/paths.py), and the
device profiles' TOML files ship with `devices.profiles`. Metadata and dependencies: pyproject.toml."""
from setuptools import find_namespace_packages, find_packages, setup

CONFIGS = ["fas_control.configs"] + [f"fas_control.configs.{p}" for p in find_namespace_packages("configs")]

setup(
    packages=find_packages(include=["fas_control*"]) + CONFIGS
    + [f"fas_control.{p}" for p in find_packages(include=["devices*", "sim*"])],
    package_dir={"fas_control.configs": "configs", "fas_control.devices": "devices", "fas_control.sim": "sim"},
    package_data={**{p: ["*.toml", "*.md"] for p in CONFIGS}, "fas_control.devices.profiles": ["*.toml"],
                  "fas_control.devices": ["firmware/*/*.ino"], "fas_control.stage": ["page/*"]},
    include_package_data=False,
)
