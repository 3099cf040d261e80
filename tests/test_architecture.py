"""The dependency rule of docs/architecture.md ("Layers"), checked by tools.

* import-linter runs the contracts of pyproject.toml (``[tool.importlinter]``): the layers,
  no cycles inside a layer, no file-format or CLI packages in the core;
* no module imports a private name (``_x``) of another module of the package;
* mypy (``[tool.mypy]``) is clean on the package.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "inertia_study"


def test_import_contracts_are_kept():
    lint_imports = Path(sys.executable).with_name("lint-imports")
    assert lint_imports.exists(), f"{lint_imports} missing: install the test extra (pip install -e '.[test]')"
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))  # this checkout's package
    done = subprocess.run([str(lint_imports), "--no-cache", "--no-logo", str(ROOT / "pyproject.toml")],
                          cwd=ROOT, env={**os.environ, "PYTHONPATH": path}, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def is_private(name: str) -> bool:
    """``_x`` but not ``__x__``."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def is_module(name: str) -> bool:
    """``name`` (dotted) is a module or package of inertia_study."""
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def dotted(node: ast.expr) -> str | None:
    """``a.b.c`` of a chain of attributes on a name, else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = dotted(node.value)
        return f"{base}.{node.attr}" if base else None
    return None


def private_imports(source: str, module: str, *, is_package: bool = False) -> list[str]:
    """Private names of other inertia_study modules that ``source`` (module ``module``) uses."""
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    modules: dict[str, str] = {}  # local name -> the inertia_study module it is bound to
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            if not base.startswith("inertia_study"):
                continue
            for alias in node.names:
                if is_private(alias.name) or any(is_private(part) for part in base.split(".")):
                    found.append((node.lineno, f"from {base} import {alias.name}"))
                if is_module(f"{base}.{alias.name}"):
                    modules[alias.asname or alias.name] = f"{base}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("inertia_study"):
                    if any(is_private(part) for part in alias.name.split(".")):
                        found.append((node.lineno, f"import {alias.name}"))
                    modules[alias.asname or "inertia_study"] = alias.name if alias.asname else "inertia_study"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            name = dotted(node.value)
            if name is None:
                continue
            head, _, rest = name.partition(".")
            if head in modules:
                target = ".".join(filter(None, [modules[head], rest]))
                if target != module and is_module(target):
                    found.append((node.lineno, f"{name}.{node.attr}"))
    return [f"line {line}: {what}" for line, what in sorted(found)]


def test_the_private_name_check_sees_both_spellings():
    source = ("from inertia_study.dynamics.backends import batched\n"
              "from inertia_study.analysis.statistics import _Accumulator\n"
              "import inertia_study.model.robot as robot\n"
              "batched._crba_batch()\nrobot._hidden\nself._mine\nbatched.__name__\n")
    assert private_imports(source, "inertia_study.dynamics.complexity") == [
        "line 2: from inertia_study.analysis.statistics import _Accumulator",
        "line 4: batched._crba_batch",
        "line 5: robot._hidden",
    ]


def test_no_module_uses_private_names_of_another():
    offences = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        is_package = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_package else parts)
        offences += [f"{path.relative_to(ROOT)}: {o}"
                     for o in private_imports(path.read_text(), module, is_package=is_package)]
    assert not offences, "private names used across modules:\n" + "\n".join(offences)


def test_mypy_is_clean():
    from mypy import api

    stdout, stderr, status = api.run(["--config-file", str(ROOT / "pyproject.toml"),
                                      "--cache-dir", str(ROOT / ".mypy_cache"), str(PACKAGE)])
    assert status == 0, stdout + stderr
