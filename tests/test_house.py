"""The house's size rules, read from the source (ast): small modules, short functions, a
short top level.

- No module in ``src/hydroservo`` over ``MAX_MODULE_LINES`` lines.
- No function (or method) over ``MAX_FUNCTION_LINES`` lines, from its ``def`` to its last
  line, unless its docstring says why in a sentence with ``LONG_BECAUSE`` in it
  ("This function is long because ...").
- The top level of the package holds at most ``MAX_TOP_LEVEL`` entries besides
  ``__init__.py`` and ``data/``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "hydroservo"
MAX_MODULE_LINES = 900
MAX_FUNCTION_LINES = 150
MAX_TOP_LEVEL = 12
LONG_BECAUSE = "is long because"
TOP_LEVEL_EXEMPT = {"__init__.py", "data", "__pycache__"}


def modules(root: Path = PACKAGE) -> list[Path]:
    """Every Python module under ``root``."""
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def long_modules(paths: list[Path]) -> list[str]:
    """``path: N lines`` for each module over ``MAX_MODULE_LINES`` lines."""
    found = []
    for path in paths:
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_MODULE_LINES:
            found.append(f"{path}: {lines} lines")
    return found


def long_functions(path: Path) -> list[str]:
    """``path:line name: N lines`` for each function of the module over
    ``MAX_FUNCTION_LINES`` lines whose docstring does not say why."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        lines = node.end_lineno - node.lineno + 1
        docstring = ast.get_docstring(node) or ""
        if lines > MAX_FUNCTION_LINES and LONG_BECAUSE not in " ".join(docstring.split()):
            found.append(f"{path}:{node.lineno} {node.name}: {lines} lines")
    return found


def top_level(root: Path = PACKAGE) -> list[str]:
    """The package's top-level entries that count toward ``MAX_TOP_LEVEL``."""
    return sorted(p.name for p in root.iterdir() if p.name not in TOP_LEVEL_EXEMPT)


def test_the_package_is_found():
    assert (PACKAGE / "__init__.py").is_file()
    assert len(modules()) > 50


def test_no_module_over_the_limit():
    found = long_modules(modules())
    assert found == [], f"over {MAX_MODULE_LINES} lines: split them:\n" + "\n".join(found)


def test_no_function_over_the_limit_unless_it_says_why():
    found = [item for path in modules() for item in long_functions(path)]
    assert found == [], (
        f"over {MAX_FUNCTION_LINES} lines: split them, or say why in the docstring "
        f"('... {LONG_BECAUSE} ...'):\n" + "\n".join(found)
    )


def test_top_level_is_short():
    entries = top_level()
    assert len(entries) <= MAX_TOP_LEVEL, entries


def _function(name: str, body_lines: int, docstring: str) -> str:
    body = "".join(f"    x{i} = {i}\n" for i in range(body_lines))
    return f'def {name}():\n    """{docstring}"""\n{body}'


@pytest.mark.parametrize(
    "body_lines, docstring, flagged",
    [
        (MAX_FUNCTION_LINES - 2, "Short enough.", False),  # 150 lines with def and docstring
        (MAX_FUNCTION_LINES - 1, "One line too many.", True),
        (MAX_FUNCTION_LINES + 50, "It is long\n    because of a reason.", False),
        (MAX_FUNCTION_LINES + 50, "Long, for no reason given.", True),
    ],
)
def test_the_function_rule_flags_what_it_should(tmp_path, body_lines, docstring, flagged):
    module = tmp_path / "m.py"
    module.write_text(_function("f", body_lines, docstring), encoding="utf-8")
    assert bool(long_functions(module)) is flagged


def test_the_function_rule_reads_methods_and_nested_functions(tmp_path):
    inner = "".join(f"        {line}\n" for line in _function("g", 200, "Nested.").splitlines())
    module = tmp_path / "m.py"
    module.write_text(f"class C:\n    def f(self):\n{inner}", encoding="utf-8")
    assert [item.split()[1] for item in long_functions(module)] == ["f:", "g:"]


def test_the_module_and_top_level_rules_flag_what_they_should(tmp_path):
    (tmp_path / "__init__.py").write_text("", encoding="utf-8")
    (tmp_path / "data").mkdir()
    (tmp_path / "big.py").write_text("x = 1\n" * (MAX_MODULE_LINES + 1), encoding="utf-8")
    (tmp_path / "small.py").write_text("x = 1\n" * MAX_MODULE_LINES, encoding="utf-8")
    assert long_modules(modules(tmp_path)) == [
        f"{tmp_path / 'big.py'}: {MAX_MODULE_LINES + 1} lines"
    ]
    for i in range(MAX_TOP_LEVEL - 2):
        (tmp_path / f"room{i}").mkdir()
    assert len(top_level(tmp_path)) == MAX_TOP_LEVEL
    (tmp_path / "one_more.py").write_text("", encoding="utf-8")
    assert len(top_level(tmp_path)) == MAX_TOP_LEVEL + 1
