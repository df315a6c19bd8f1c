"""Fixtures of the end-to-end suite (helpers are in ``e2e_support``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from e2e_support import binary


@pytest.fixture(scope="session")
def vpp() -> Path:
    return binary("vpp", "VPP_BIN")


@pytest.fixture(scope="session")
def vpp_bridge() -> Path:
    return binary("vpp-bridge", "VPP_BRIDGE_BIN")
