"""Stable-Baselines3's env checker on the binding (`make crosscheck`: needs PyTorch, so it is
not part of `make test`, whose gymnasium checker covers the same API)."""
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import auvtrack


def test_stable_baselines3s_checker_passes():
    sb3_check_env(auvtrack.TrackingEnv(p=0.25, seed=5), warn=True)
