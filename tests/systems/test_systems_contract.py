"""Every built-in system passes the same contract (designgallery.testing.check_system).

Each system is built with small options so the suite stays quick; the checks are the
same ones a user runs on their own system.
"""
from __future__ import annotations

import importlib.util

import pytest

import designgallery as dg
from designgallery.systems import REGISTRY
from designgallery.testing import check_system

# quick options per system: small images, short simulations
QUICK = {
    "blobs": {},
    "pendulum": {},
    "protein": {},
    "ct": {},
    "lighting": {},
    "photo": {},
    "particles": {},
    "hopper": {"duration": 8.0, "fps": 2},
    "blender": {"thumbnail": [32, 24], "samples": 4, "full": [64, 50], "full_samples": 4, "full_denoise": False},
    "blender-lights": {"positions": 2, "samples": 4, "full": [64, 50], "full_samples": 4},
}


def test_every_registered_system_has_quick_options():
    # the command system needs a user's program; it is checked in test_command_system.py
    assert set(REGISTRY) - {"command"} == set(QUICK)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(QUICK))
def test_built_in_system_passes_the_contract(name):
    if importlib.util.find_spec(REGISTRY[name][0]) is None:
        pytest.fail(f"system {name!r} is registered but its module {REGISTRY[name][0]} is missing")
    check_system(dg.system(name, **QUICK[name]), n=4)
