"""The package docstring is the map of lmslam.sim: it names every module the package has."""

import re
from pathlib import Path

import lmslam.sim


def test_the_package_docstring_names_each_of_its_modules():
    folder = Path(lmslam.sim.__file__).parent
    modules = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}
    named = set(re.findall(r"^\* ``(\w+)``(?: / ``(\w+)``)?", lmslam.sim.__doc__ or "", re.M))
    assert {m for pair in named for m in pair if m} == modules
