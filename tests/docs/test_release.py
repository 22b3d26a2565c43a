"""The release files agree: one version in pyproject.toml, the package, the CHANGELOG and CITATION.cff."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import xr1cli

ROOT = Path(__file__).resolve().parents[2]


def version() -> str:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_the_package_reports_pyprojects_version() -> None:
    assert xr1cli.__version__ == version()


def test_the_changelog_has_the_version_and_an_unreleased_section() -> None:
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = re.findall(r"^## (\S+)", text, flags=re.MULTILINE)
    assert headings[0] == "Unreleased"
    assert headings[1] == version(), "the newest released section is pyproject's version"


def test_license_and_citation_exist_and_name_the_version() -> None:
    assert "Apache License" in (ROOT / "LICENSE").read_text()
    cff = (ROOT / "CITATION.cff").read_text()
    assert f"version: {version()}" in cff and "license: Apache-2.0" in cff
    assert "Unified Vision-Motion Codes" in cff


def test_the_readme_is_short_and_starts_with_the_command() -> None:
    text = (ROOT / "README.md").read_text()
    lines = text.splitlines()
    assert len(lines) <= 150 and len(text.split()) <= 1500
    assert any("make demo" in line for line in lines[:30]), "the first command is on the first screen"
    cells = [c for line in lines if line.startswith("|") for c in line.split("|")]
    assert max(map(len, cells)) <= 300
    assert "@inproceedings" in text and "LICENSE" in text
