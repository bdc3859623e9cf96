"""Package-wide rules: the import arrows of the design, and docstring examples that run."""

import ast
import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

PACKAGES = ("v2sf_data", "loaders", "v2sf_sim", "v2sf_eval", "leaderboard")
ALLOWED_IMPORTS = {
    "v2sf_data": set(),
    "loaders": {"v2sf_data"},
    "v2sf_sim": {"v2sf_data", "loaders"},
    "v2sf_eval": {"v2sf_sim", "v2sf_data", "loaders"},
    "leaderboard": {"v2sf_eval", "v2sf_data"},
}


def modules(package: str):
    root = importlib.import_module(package)
    yield root
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        yield importlib.import_module(info.name)


def imported_packages(module) -> set[str]:
    tree = ast.parse(Path(module.__file__).read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found & set(PACKAGES)


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_follow_the_design_arrows(package):
    for module in modules(package):
        forbidden = imported_packages(module) - ALLOWED_IMPORTS[package] - {package}
        assert not forbidden, f"{module.__name__} imports {sorted(forbidden)}, against the design's arrows"


def test_docstring_examples_run():
    attempted = 0
    for package in PACKAGES:
        for module in modules(package):
            result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
            assert result.failed == 0, f"doctest failures in {module.__name__}"
            attempted += result.attempted
    assert attempted >= 15
