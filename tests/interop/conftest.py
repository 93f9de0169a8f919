"""Shared fixtures: paths of the test cases shipped with the installed ANDES package."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def andes_cases() -> Path:
    """Directory of ANDES's bundled cases (the test is skipped without ANDES)."""
    andes = pytest.importorskip("andes")
    return Path(andes.__file__).parent / "cases"


@pytest.fixture(scope="session")
def kundur_raw(andes_cases) -> Path:
    return andes_cases / "kundur" / "kundur.raw"


@pytest.fixture(scope="session")
def kundur_dyr(andes_cases) -> Path:
    return andes_cases / "kundur" / "kundur_full.dyr"


@pytest.fixture(scope="session")
def ieee14_raw(andes_cases) -> Path:
    return andes_cases / "ieee14" / "ieee14.raw"


@pytest.fixture(scope="session")
def pst_kundur() -> Path:
    return DATA / "kundur_two_area_pst.m"
