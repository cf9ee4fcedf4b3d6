"""Simulation-based calibration, small run (the full one: scripts/sbc.py, docs/sbc.md)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from ._dating_cases import script_module


@pytest.mark.slow
def test_sbc_30_datasets_ranks_uniform_and_coverage():
    sbc = script_module("sbc")
    ranks, cov, _ = sbc.ranks(30, seed=0, fast=True, workers=2)
    n = ranks.shape[0]
    for j, name in enumerate(sbc.PARAMS):
        h = np.histogram(ranks[:, j], bins=5, range=(0, 100))[0]
        assert stats.chisquare(h).pvalue > 1e-3, (name, h)
        # 90 % intervals: binomial(30, 0.9) 99.9 % range is about [21, 30]
        assert cov[:, j, 1].sum() >= stats.binom(n, 0.9).ppf(0.001), name
        assert stats.binom(n, 0.5).ppf(0.001) <= cov[:, j, 0].sum() <= stats.binom(
            n, 0.5).ppf(0.999), name
