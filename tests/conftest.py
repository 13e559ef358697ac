"""Shared pytest fixtures: the repository root and the real sensor samples in ../shared/realdata."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REALDATA = ROOT.parent / "shared" / "realdata"


@pytest.fixture(scope="session")
def realdata() -> Path:
    """``../shared/realdata`` beside the repository; tests using it skip when it is absent."""
    if not REALDATA.is_dir():
        pytest.skip(f"real sensor samples not found at {REALDATA}")
    return REALDATA


@pytest.fixture(scope="session")
def twin_quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The digital twin's ``quick`` preset (seed 0), generated once per test session."""
    from ross.sim import generate

    out = tmp_path_factory.mktemp("twin_quick")
    generate(out, preset="quick", seed=0, overrides=["progress=false"])
    return out


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip tests marked ``gpu`` when no CUDA device is usable."""
    try:
        import torch

        has_gpu = torch.cuda.is_available()
    except Exception:  # pragma: no cover - torch import failure shows elsewhere
        has_gpu = False
    if has_gpu:
        return
    skip = pytest.mark.skip(reason="needs a CUDA device")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)
