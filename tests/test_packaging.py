"""Every shipped command must work after a plain `pip install`: each module that renderer/
and cli/ import (anywhere in a file, function bodies included) is in the standard library,
one of the package's own, or provided by a distribution in pyproject's `dependencies`."""
import ast
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("renderer", "cli")


def _normalized(name):
    """A distribution's name as PEP 503 compares them."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _dependencies():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {_normalized(re.match(r"[A-Za-z0-9._-]+", d).group(0))
            for d in project.get("dependencies", [])}


def _imported_modules():
    """{top-level module: [files importing it]} over the shipped packages."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    found.setdefault(name.split(".")[0], []).append(
                        str(path.relative_to(ROOT)))
    return found


def test_the_walk_finds_the_imports_it_must():
    found = _imported_modules()
    assert {"numpy", "numba", "click", "trimesh", "OpenImageIO", "tomllib"} <= set(found)


def test_every_import_of_shipped_code_comes_with_a_plain_install():
    dependencies = _dependencies()
    providers = importlib.metadata.packages_distributions()
    missing = []
    for module, files in sorted(_imported_modules().items()):
        if module in sys.stdlib_module_names or module in PACKAGES:
            continue
        distributions = {_normalized(d) for d in providers.get(module, [])}
        if not distributions & dependencies:
            missing.append(f"{module} (imported by {', '.join(sorted(set(files)))}; provided "
                           f"by {sorted(distributions) or 'nothing installed'})")
    assert not missing, "not in pyproject's dependencies: " + "; ".join(missing)
