"""Fixtures of the metric tests: the authors' released results and synthetic free-space maps like theirs."""
from __future__ import annotations

from pathlib import Path

import pytest
import torch
import torch.nn.functional as F


@pytest.fixture(autouse=True)
def _one_thread():
    """The metric tests are small: one intra-op thread avoids thread contention on a shared 2-core machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def authors_fixtures(authors_dir: Path) -> Path:
    """The authors' released data: tests/conftest.py's ``authors_dir`` ($ESM_LIT_AUTHORS_FIXTURES, else
    ../shared/fixtures/authors beside the repository root), which must hold DataForPlot/ and derived/."""
    for sub in ("DataForPlot", "derived"):
        if not (authors_dir / sub).is_dir():
            pytest.skip(f"the authors' fixtures are incomplete: no {authors_dir / sub}")
    return authors_dir


def free_space_maps(batch: int, seed: int = 0, free_fraction: float = 0.1, size: int = 32) -> torch.Tensor:
    """(batch, size, size) float64 maps like the authors' GT: smooth random free regions (1) rendered at 8x the
    resolution and area-averaged down, so boundary cells take grey values, most cells are 0."""
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(batch, 1, 2 * size, 2 * size, generator=g, dtype=torch.float64)
    k = torch.exp(-torch.arange(-6, 7, dtype=torch.float64) ** 2 / 18.0)
    k = k / k.sum()
    smooth = F.conv2d(F.conv2d(noise, k.view(1, 1, 1, -1), padding=(0, 6)), k.view(1, 1, -1, 1), padding=(6, 0))
    fine = F.interpolate(smooth, size=8 * size, mode="bilinear", align_corners=False)
    thr = torch.quantile(fine.flatten(1), 1 - free_fraction, dim=1).view(batch, 1, 1, 1)
    return F.avg_pool2d((fine > thr).to(torch.float64), 8).squeeze(1)


@pytest.fixture(scope="session")
def _maps() -> tuple[torch.Tensor, torch.Tensor]:
    target = free_space_maps(6, seed=1)
    g = torch.Generator().manual_seed(2)
    preds = 0.7 * target + 0.3 * free_space_maps(6, seed=3) + 0.1 * torch.rand(target.shape, generator=g,
                                                                              dtype=torch.float64)
    return preds, target


@pytest.fixture
def maps(_maps) -> tuple[torch.Tensor, torch.Tensor]:
    """A structured batch: GT free-space maps and noisy, partly wrong predictions of them, (6, 32, 32) each."""
    return _maps[0].clone(), _maps[1].clone()


@pytest.fixture(scope="session")
def make_free_space_maps():
    """The ``free_space_maps(batch, seed, free_fraction, size)`` generator, for tests that need their own maps."""
    return free_space_maps
