"""The schema reference, generated from the pydantic models so that it never drifts.

:func:`schema_reference` gives one table per section (field, type, default, description with
units); ``python -m formation_env.config`` prints it with a short introduction (the source of
``configs/README.md``), and ``python -m formation_env.config FILE...`` validates files.
"""

from __future__ import annotations

import sys
import types
import typing
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from formation_env.config.errors import ConfigError
from formation_env.config.loader import load_config
from formation_env.config.scenario import ScenarioConfig
from formation_env.config.sections import (
    AgentConfig,
    ApproachConfig,
    DespawnEvent,
    ExitEvent,
    FormationConfig,
    LatticeConfig,
    PolicyConfig,
    RandomEvents,
    SpawnEvent,
    TaskConfig,
    WorldConfig,
)
from formation_env.sim.specs import (
    Arena,
    CircleObstacle,
    LidarSpec,
    PolygonObstacle,
    RobotSpec,
    SegmentObstacle,
)

__all__ = ["main", "schema_reference"]


def _type_name(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        return _type_name(args[0])
    if origin is Union or origin is types.UnionType:
        return " | ".join(_type_name(a) for a in args)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if origin in (list, tuple, dict):
        return f"{origin.__name__}[{', '.join(_type_name(a) for a in args)}]"
    if annotation is type(None):
        return "null"
    if annotation is Any:
        return "any"
    return getattr(annotation, "__name__", str(annotation))


def _default_text(field: Any) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
        if isinstance(value, BaseModel):
            return "(section defaults)"
        return repr(value)
    if field.default is PydanticUndefined:
        return "required"
    if field.default is None:
        return "null"
    return repr(field.default)


_REFERENCE_SECTIONS: list[tuple[str, type[BaseModel]]] = [
    ("(top level)", ScenarioConfig),
    ("world", WorldConfig),
    ("world.arena", Arena),
    ("world.obstacles[] (type: circle)", CircleObstacle),
    ("world.obstacles[] (type: segment)", SegmentObstacle),
    ("world.obstacles[] (type: polygon)", PolygonObstacle),
    ("robot", RobotSpec),
    ("lidar", LidarSpec),
    ("formation", FormationConfig),
    ("agents[]", AgentConfig),
    ("agents.lattice", LatticeConfig),
    ("events[] (type: spawn)", SpawnEvent),
    ("events[].approach", ApproachConfig),
    ("events[] (type: despawn)", DespawnEvent),
    ("events[] (type: exit)", ExitEvent),
    ("events[] (type: random)", RandomEvents),
    ("task", TaskConfig),
    ("policy", PolicyConfig),
]


def schema_reference() -> str:
    """A reference table of every section: field, type, default, description with units.

    Markdown tables (with reStructuredText double backticks; ``.replace("``", "`")`` for pure
    Markdown), generated from the pydantic models so that it never drifts from the schema.
    """
    parts: list[str] = []
    for title, model in _REFERENCE_SECTIONS:
        doc = (model.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        doc = " ".join(doc.split())
        parts += [f"``{title}`` -- {model.__name__}: {doc}", ""]
        parts += ["| field | type | default | description |", "|---|---|---|---|"]
        for name, field in model.model_fields.items():
            if name == "type":
                continue
            desc = field.description or ""
            if not desc and _type_name(field.annotation).startswith("tuple[float, float]"):
                desc = "(x, y), world frame, m"
            desc = desc.replace("|", "\\|")
            type_text = _type_name(field.annotation).replace("|", "\\|")
            default = _default_text(field).replace("|", "\\|")
            parts.append(f"| ``{name}`` | {type_text} | {default} | {desc} |")
        parts.append("")
    return "\n".join(parts)


_README_HEAD = """\
# Scenario configs

A scenario is one YAML file; `thesis/` holds the thesis's experiments, `examples/` small
configs exercising each feature. `train/` is not scenarios: `train/tasks/` holds the learner
tasks (schema `formation_env.config.learner.LearnerTaskConfig`, see docs/learning.md) and
`train/*.yaml` the train configs of `train.py` (`baselines.learned.config.TrainConfig`);
`list_configs()` leaves that folder out. Load a scenario by path or by name:

```python
from formation_env.config import load_config
cfg = load_config("thesis/basic_4", lidar={"noise_std": 0.01}, overrides=["world.max_time=30"])
```

A shipped config's name is its path under `configs/` without suffix (`thesis/basic_4`;
`list_configs()` lists them all, `list_configs("thesis")` one folder). The bare stem
(`basic_4`) works too while exactly one file has it; otherwise the error lists the candidates.

Each keyword is a top-level section deep-merged over the file; `overrides` (the CLI's `--set`)
are dotted `key=value` strings with YAML values: `agents[0].distance=1.0`,
`agents.lattice.n=7`. Validate files with `python -m formation_env.config FILE...`.
Errors name every offending field, e.g. `agents[2].position: nexus_3 overlaps nexus_1 ...`.
Types are strict: an `int` (a count or id) must be an integer (`true`, `1.5` and `1.0` are
errors), a `bool` must be `true`/`false` (not `1` or `"yes"`), and a `float` takes integers
(`max_time: 60`) but not booleans or quoted numbers.

Units: m, s, rad, m/s (fields ending in `_deg` are degrees). `formation.distance` is the
desired LIDAR reading to a neighbour's mast surface, so settled centre distances are
`distance + robot.mast_radius`. Ids are `nexus_1, nexus_2, ...` and never reused in an episode.

A `spawn` that joins a generated lattice needs a free slot's coordinates. The lattice's
nominal starts and its free boundary slots (the Henneberg insertion points, next to two
adjacent robots) come from the config itself:

```python
import numpy as np
from formation_env.config import load_config
from formation_env.sim.lattice import free_boundary_slots

cfg = load_config("examples/lattice_7")
agents = cfg.initial_agents()  # nominal starts: no jitter without a generator
centres = np.array([a.position for a in agents])
for xy, (i, j) in free_boundary_slots(centres, cfg.lattice_spacing)[:3]:
    print(f"free slot ({xy[0]:.3f}, {xy[1]:.3f}) m beside {agents[i].name} and {agents[j].name}")
```

(`free slot (1.078, 0.994) m beside nexus_2 and nexus_3`, ...): put the spawn's `position`
there. Random joins (`type: random` with `join_mode: lattice`) pick free slots themselves.

This file is generated: `python -m formation_env.config > configs/README.md`.

## Schema reference

"""


def main(argv: Sequence[str]) -> int:
    """``python -m formation_env.config [FILE...]``: print the reference, or validate files."""
    if not argv:
        print(_README_HEAD + schema_reference().replace("``", "`"), end="")
        return 0
    status = 0
    for arg in argv:
        try:
            cfg = load_config(arg)
        except ConfigError as exc:
            print(exc, file=sys.stderr)
            status = 1
        else:
            print(f"{arg}: ok ({cfg.name}, {len(cfg.possible_agents())} possible agents)")
    return status
