"""The book's API page documents every module of the package."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_module_is_on_the_api_page():
    page = (ROOT / "book" / "api.md").read_text()
    documented = set(re.findall(r"automodule:: (sfdqn[\w.]*)", page))
    src = ROOT / "src"
    modules = {
        ".".join(p.relative_to(src).with_suffix("").parts)
        for p in (src / "sfdqn").rglob("*.py")
        if p.name != "__init__.py"
    }
    # a package whose __init__ holds code (sfdqn.engines: the engine seam) is a module too
    modules |= {
        ".".join(p.parent.relative_to(src).parts)
        for p in (src / "sfdqn").rglob("__init__.py")
        if re.search(r"^(def|class) ", p.read_text(), re.MULTILINE)
    }
    assert modules - documented == set(), "modules missing from book/api.md"
    assert documented - modules == set(), "book/api.md documents modules that do not exist"
