"""Small training configs that several learned-policy test files share.

A helper module, not a test file: the mutation record counts a change here as a change of
each test file that imports it (``benchmarks/mutation_sample.py``)."""

from baselines.learned.config import FormationTrainConfig

#: Three robots, 0.3 s episodes (3 steps of 0.1 s): the worlds restart quickly.
SHORT = {"name": "short", "world": {"max_time": 0.3}, "agents": {"lattice": {"n": 3, "jitter": 0.1}}}

#: :data:`SHORT` seen by a 90-ray LIDAR of 6 m range that reads -1 where no ray returns.
SHORT_LIDAR = {
    "name": "short_lidar",
    "world": {"max_time": 0.3},
    "agents": {"lattice": {"n": 3, "jitter": 0.1}},
    "lidar": {"rays": 90, "range_max": 6.0, "no_return": -1.0},
}


def short_formation(**fields) -> FormationTrainConfig:
    """A formation task on :data:`SHORT` in two worlds: 4 objects by range, a 0.2 action scale,
    16-step rollouts of one epoch, one hidden layer of 8, 1000 timesteps. ``fields`` replace
    whole top-level keys."""
    base = {
        "task": "formation",
        "scenario": SHORT,
        "num_worlds": 2,
        "observation": {"encoding": "objects_range", "objects": 4},
        "action": {"scale": 0.2},
        "hyperparameters": {"n_steps": 16, "batch_size": 32, "n_epochs": 1},
        "network": {"net_arch": [8]},
        "total_timesteps": 1000,
    }
    return FormationTrainConfig.model_validate({**base, **fields})
