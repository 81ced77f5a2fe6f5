"""Bridges to learning frameworks, each importing its framework (nothing in the package imports
them): :mod:`formation_env.integrations.sb3` (``SB3VecEnv``, stable-baselines3)."""
