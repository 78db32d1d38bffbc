"""Shared fixtures: the package must be importable (PYTHONPATH=build/python)."""
import os
import pathlib

import numpy as np
import pytest

import vcmap

SOURCE_DIR = pathlib.Path(os.environ.get("VCMAP_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))


def _find_exe():
    exe = os.environ.get("VCMAP_EXE")
    if exe and os.path.exists(exe):
        return exe
    for cand in (SOURCE_DIR / "build" / "analyzer" / "vcmap",):
        if cand.exists():
            return str(cand)
    return None


@pytest.fixture(scope="session")
def paper():
    return vcmap.Robot.paper()


@pytest.fixture(scope="session")
def single():
    return vcmap.Robot.from_yaml(SOURCE_DIR / "configs" / "examples" / "single_segment.yaml")


@pytest.fixture(scope="session")
def source_dir():
    return SOURCE_DIR


@pytest.fixture(scope="session")
def cli():
    exe = _find_exe()
    if exe is None:
        pytest.skip("the vcmap CLI is not built (set VCMAP_EXE)")
    return exe


def assert_rotation(R, tol=1e-9):
    R = np.asarray(R)
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=tol)
    assert abs(np.linalg.det(R) - 1) < tol
