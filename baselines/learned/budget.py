"""The steps a run trains: ``total_timesteps`` rounded up to whole rollouts, said out loud.

A backend learns in whole rollouts (SB3's PPO: ``n_steps * n_envs`` steps, rows for task
``formation``; RLlib: one iteration of ``n_steps * num_worlds`` world steps times the slots),
so a run asked for ``total_timesteps`` trains to the first rollout boundary at or past it,
counted from the step the session starts at. :func:`planned_steps` is that boundary and
:func:`budget_lines` the lines the trainer prints before learning.

>>> planned_steps(0, 20000, 2048)
20480
>>> planned_steps(4096, 20000, 2048)
20480
>>> planned_steps(20480, 20000, 2048)  # reached already: nothing to train
20480
>>> budget_lines(0, 20000, (2048, "n_steps 2048 x 1 env"))
['training 20480 steps: 20000 rounded up to whole rollouts of 2048 (n_steps 2048 x 1 env)']
>>> budget_lines(1024, 2048, (256, "n_steps 256 x 1 env"), resumed=True)
['resuming from step 1024 (of 2048)']
"""

from __future__ import annotations

__all__ = ["Rollout", "budget_lines", "planned_steps"]

#: ``(steps of one rollout, how it is made up)``, or None when rollouts vary in length.
Rollout = tuple[int, str] | None


def planned_steps(start: int, total: int, rollout: int | None) -> int:
    """The step count a session starting at ``start`` ends at for a budget of ``total``.

    Args:
        start: steps trained when the session starts (0, or a checkpoint's).
        total: ``total_timesteps`` asked for.
        rollout: steps of one rollout (None or <= 1: the budget is met exactly).
    """
    if total <= start:
        return start
    if rollout is None or rollout <= 1:
        return total
    return start + -(-(total - start) // rollout) * rollout


def budget_lines(start: int, total: int, rollout: Rollout, *, resumed: bool = False) -> list[str]:
    """What the trainer says about its budget before learning (module docstring).

    Args:
        start: steps trained when the session starts.
        total: ``total_timesteps`` asked for.
        rollout: the backend's :data:`Rollout`.
        resumed: the session continues a checkpoint.
    """
    size, note = rollout if rollout is not None else (None, "")
    planned = planned_steps(start, total, size)
    lines = [f"resuming from step {start} (of {planned})"] if resumed else []
    if start >= total:
        if resumed:
            lines.append(
                f"total_timesteps {total} is reached already: no training, finishing the run at step {start}"
            )
        return lines
    if planned != total:
        lead = f"training {planned} steps" if start == 0 else f"training to step {planned}"
        lines.append(f"{lead}: {total} rounded up to whole rollouts of {size} ({note})")
    return lines
