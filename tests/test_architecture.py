"""The package architecture read from the code: dependencies point down, and every package.xml declares what its package imports."""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import REPO

SRC = REPO / "src"
OURS = ("rsb_msgs", "rsb_common", "rsb_lead", "rsb_barrel", "rsb_sim", "rsb_experiments")
BOTTOM = ("rsb_msgs", "rsb_common")
# what each package may import among ours
ALLOWED = {
    "rsb_common": {"rsb_msgs", "rsb_common"},
    "rsb_lead": {"rsb_msgs", "rsb_common", "rsb_lead"},
    "rsb_barrel": {"rsb_msgs", "rsb_common", "rsb_barrel"},
    "rsb_sim": {"rsb_msgs", "rsb_common", "rsb_sim"},
    "rsb_experiments": set(OURS),
}
PYTHON_PACKAGES = tuple(ALLOWED)
# imported top-level module -> rosdep key (our own packages are their own keys)
ROSDEP = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "rclpy": "rclpy",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "std_msgs": "std_msgs",
    "std_srvs": "std_srvs",
    "geometry_msgs": "geometry_msgs",
    "nav_msgs": "nav_msgs",
    "sensor_msgs": "sensor_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "builtin_interfaces": "builtin_interfaces",
    "visualization_msgs": "visualization_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "action_msgs": "action_msgs",
    "ament_index_python": "ament_index_python",
    "pytest": "python3-pytest",
    "setuptools": None,     # the build tool itself (setup.py), declared by ament_python
    **{p: p for p in OURS},
}


def _optional(tree) -> set[int]:
    """ids of the import nodes inside `try: ... except ImportError` (optional dependencies, e.g. numba)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                for h in node.handlers):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return out


def imported_modules(path: Path) -> set[str]:
    """Top-level modules a file needs: absolute imports, without the optional ones (relative imports stay in the package)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    optional = _optional(tree)
    found = set()
    for node in ast.walk(tree):
        if id(node) in optional:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


def package_imports(pkg: str, src: Path = SRC) -> dict[str, set[str]]:
    """{imported top-level module: files importing it} for every .py of src/<pkg>/ (tests included)."""
    out: dict[str, set[str]] = {}
    for f in sorted((src / pkg).rglob("*.py")):
        for mod in imported_modules(f):
            out.setdefault(mod, set()).add(str(f.relative_to(src)))
    return out


def layering_violations(src: Path = SRC) -> list[str]:
    """'file imports pkg' for every import of one of our packages that the layering does not allow."""
    bad = []
    for pkg in dict.fromkeys((*BOTTOM, *PYTHON_PACKAGES)):
        if not (src / pkg).is_dir():
            continue
        allowed = ALLOWED.get(pkg, set(BOTTOM))
        for mod, files in package_imports(pkg, src).items():
            if mod in OURS and mod not in allowed:
                bad += [f"{f} imports {mod}" for f in sorted(files)]
    return bad


def declared(pkg: str, src: Path = SRC, tests: bool = False) -> set[str]:
    """The run and build dependencies package.xml declares (tests: and its test dependencies)."""
    root = ET.parse(src / pkg / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_depend", "build_export_depend") + (("test_depend",) if tests else ())
    return {e.text.strip() for t in tags for e in root.iter(t) if e.text}


def missing_dependencies(pkg: str, src: Path = SRC) -> dict[str, list[str]]:
    """{rosdep key: files importing it} for every key the package's code needs and its package.xml lacks;
    an import with no known key is reported as 'unknown:<module>'."""
    have = {False: declared(pkg, src) | {pkg}, True: declared(pkg, src, tests=True) | {pkg}}
    stdlib = set(sys.stdlib_module_names)
    missing: dict[str, list[str]] = {}
    for mod, files in package_imports(pkg, src).items():
        if mod in stdlib or mod == "__future__":
            continue
        key = ROSDEP.get(mod, f"unknown:{mod}")
        # code needs a run dependency; a file under test/ is satisfied by a test_depend too
        lacking = [f for f in files if key is not None and key not in have[f.split("/")[1] == "test"]]
        if lacking:
            missing[key] = sorted(lacking)
    return missing


def test_dependencies_point_down():
    """rsb_msgs and rsb_common import none of the packages above them; rsb_lead, rsb_barrel and rsb_sim import only those two."""
    bad = layering_violations()
    assert not bad, "imports against the layering:\n  " + "\n  ".join(bad)


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_package_xml_declares_every_import(pkg):
    missing = missing_dependencies(pkg)
    assert not missing, f"src/{pkg}/package.xml lacks " + "; ".join(
        f"{key} (imported by {', '.join(files)})" for key, files in sorted(missing.items()))


def test_rsb_lead_package_does_not_declare_the_simulator():
    assert not declared("rsb_lead") & {"rsb_sim", "rsb_barrel", "rsb_experiments"}


def _tree(tmp_path: Path, files: dict[str, str], xml: dict[str, str]) -> Path:
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    for pkg, deps in xml.items():
        body = "".join(f"<exec_depend>{d}</exec_depend>" for d in deps.split())
        (tmp_path / pkg / "package.xml").write_text(f"<package format='3'><name>{pkg}</name>{body}</package>")
    return tmp_path


def test_the_checks_catch_an_upward_import_and_an_undeclared_dependency(tmp_path):
    src = _tree(tmp_path, {
        "rsb_lead/rsb_lead/a.py": "import math\nfrom rsb_sim.laser import scan\nimport scipy.optimize\n"
                                  "try:\n    import numba\nexcept ImportError:\n    pass\n",
        "rsb_common/rsb_common/b.py": "from rsb_lead import planner\nimport numpy as np\nimport mystery\n",
    }, {"rsb_lead": "rsb_common python3-numpy", "rsb_common": "python3-numpy"})
    assert layering_violations(src) == ["rsb_common/rsb_common/b.py imports rsb_lead",
                                        "rsb_lead/rsb_lead/a.py imports rsb_sim"]
    assert missing_dependencies("rsb_lead", src) == {"rsb_sim": ["rsb_lead/rsb_lead/a.py"],
                                                      "python3-scipy": ["rsb_lead/rsb_lead/a.py"]}
    assert missing_dependencies("rsb_common", src) == {"rsb_lead": ["rsb_common/rsb_common/b.py"],
                                                        "unknown:mystery": ["rsb_common/rsb_common/b.py"]}
