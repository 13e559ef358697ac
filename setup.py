"""Packaging beyond pyproject.toml: the Hydra configs of ``conf/`` ship inside the package.

``conf/`` stays at the repository root (train.py and the docs name it); in a wheel it is the
package ``ross.conf`` (``ross/conf/*.yaml``), which :data:`ross.config.CONF_DIR` finds when no
checkout is beside the package.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["ross", "ross.*"]), "ross.conf"],
    package_dir={"ross.conf": "conf"},
    package_data={"ross.calib": ["energy_models/*.json"], "ross.conf": ["*.yaml", "**/*.yaml"]},
)
