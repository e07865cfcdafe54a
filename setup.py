"""The wheel's package layout (the rest of the metadata is in pyproject.toml).

The wheel holds the ``ddr_pursuit`` package only: the product (controller, bridge, runtime,
sim). The workshop in ``tools/`` (benchmarks, studies, the QEMU launcher), the tests and
``conftest.py`` stay in the checkout (``tests/test_packaging.py`` checks the wheel).
"""
from setuptools import find_packages, setup

setup(packages=find_packages(include=["ddr_pursuit", "ddr_pursuit.*"]))
