"""Which packages the sac-confocal distribution installs (all other metadata is in pyproject.toml).

The shipped rigs and scenes stay in the top-level ``resources/`` folder of the source tree;
the wheel and the sdist carry them as the package data of ``engine.shipped``, where an
installed sac finds them (``engine/resources.py``). The top-level ``docs/`` pages travel the
same way as ``sacapp.docs``, which the GUI's Help renders (``sacapp/help.py``).
"""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["engine", "engine.*", "sacapp", "sacapp.*"]),
                "engine.shipped", "sacapp.docs"],
      package_dir={"engine.shipped": "resources", "sacapp.docs": "docs"})
