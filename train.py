"""Train a learner policy: ``python train.py --config configs/train/join_near.yaml``.

A thin entry point, the same as ``formation-env train``: the options are in
:mod:`baselines.learned.cli` (``--help``), the run's files in :mod:`baselines.learned.pipeline`.
"""

import sys

from baselines.learned.cli import main

if __name__ == "__main__":
    sys.exit(main())
