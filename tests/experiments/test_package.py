"""The package docstring is the map of experiments.common: it names every module the package has."""

import re
from pathlib import Path

import experiments.common


def test_the_package_docstring_names_each_of_its_modules():
    folder = Path(experiments.common.__file__).parent
    modules = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}
    assert set(re.findall(r"^- `(\w+)`:", experiments.common.__doc__ or "", re.M)) == modules
