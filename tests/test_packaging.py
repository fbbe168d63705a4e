"""The wheel holds every fabkit package: pyproject.toml lists its packages by name, so a new
subpackage that is not listed installs from a source checkout (editable) but is missing from a
plain ``pip install .`` (CI's and a user's)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _listed() -> set[str]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return set(data["tool"]["setuptools"]["packages"])


def _on_disk() -> set[str]:
    return {".".join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / "fabkit").rglob("__init__.py")}


def test_every_subpackage_is_listed_in_pyproject():
    missing = _on_disk() - _listed()
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(missing)}"


def test_the_check_sees_a_missing_package():
    assert "fabkit.motion" in _on_disk()
    assert {"fabkit.motion"} & (_on_disk() - (_listed() - {"fabkit.motion"}))
