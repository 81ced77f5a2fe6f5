"""Config errors: :class:`ConfigError` and the translation of pydantic's errors into it.

Every problem is a ``(field_path, message)`` pair, with paths written as in YAML
(``agents[2].position``, ``events[0].type``). Pydantic's own locations are cleaned of the
discriminator tags it inserts for unions, unknown keys get a did-you-mean, and cross-field
checks raise :class:`ConfigProblems` from inside a validator so that their paths survive.
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Union

from pydantic import BaseModel, ValidationError

from formation_env.util.atomic import WriteError

__all__ = ["ConfigError", "ConfigProblems", "Origin", "cli_error_lines", "format_loc", "problems_from"]


#: Where a problem came from: ``("override", "lidar.rays=abc")`` (a dotted ``key=value``
#: override, the CLI's ``--set``) or ``("keyword", "lidar")`` (a section keyword argument).
Origin = tuple[str, str]


class ConfigError(ValueError):
    """An invalid config (a scenario by default; ``kind`` names others, e.g. a task config).

    ``str(error)`` names the source file (when there is one) and lists every problem on its
    own line as ``field.path[i].name: problem``. A problem that lies under a value an override
    or a section keyword set is prefixed with that override, and then the file is not called
    wrong::

        invalid scenario config (.../basic_4.yaml with overrides): override lidar.rays=abc: lidar.rays: ...

    Attributes:
        problems: ``[(field_path, message), ...]``; ``field_path`` is ``""`` for problems of
            the file or the call as a whole.
        origins: one tuple per problem of the :data:`Origin` s it is attributed to; empty for
            a problem of the base config (the file, dict or object).
        source: the file the config came from, or ``None``.
    """

    def __init__(
        self,
        problems: str | Sequence[tuple[str, str]],
        source: str | Path | None = None,
        origins: Sequence[Sequence[Origin]] | None = None,
        kind: str = "scenario config",
    ) -> None:
        if isinstance(problems, str):
            problems = [("", problems)]
        self.problems: list[tuple[str, str]] = list(problems)
        self.origins: list[tuple[Origin, ...]] = (
            [tuple(o) for o in origins] if origins is not None else [()] * len(self.problems)
        )
        if len(self.origins) != len(self.problems):
            raise ValueError(f"origins: {len(self.origins)} entries for {len(self.problems)} problems")
        self.source: str | None = None if source is None else str(source)
        #: What was invalid, for the message's first words: ``"scenario config"``, ``"task config"``...
        self.kind = kind
        super().__init__(self.format())

    def format(self, labels: Mapping[str, str] | None = None) -> str:
        """The message; ``labels`` renames origin kinds (the CLI shows ``override`` as ``--set``).

        One problem: one line. Several: a header line, then one indented line per problem.
        """
        labels = labels or {}
        lines = []
        for (path, msg), origins in zip(self.problems, self.origins, strict=True):
            line = f"{path}: {msg}" if path else msg
            named = ", ".join(f"{labels.get(kind, kind)} {text}" for kind, text in origins)
            lines.append(f"{named}: {line}" if named else line)
        if not self.source:
            where = ""
        elif all(self.origins):  # nothing wrong with the file itself
            where = f" ({self.source} with overrides)"
        else:
            where = f" in {self.source}"
        if len(lines) == 1:
            return f"invalid {self.kind}{where}: {lines[0]}"
        head = f"invalid {self.kind}{where} ({len(lines)} problems):"
        return "\n".join([head, *(f"  {line}" for line in lines)])


#: How the command lines name the origins of config problems: an override is a ``--set``.
CLI_ORIGIN_LABELS = {"override": "--set"}


def cli_error_lines(exc: BaseException) -> list[str]:
    """What ``formation-env`` and ``train.py`` print for a refused request: one line, or a
    header and one line per config problem (never a traceback)."""
    if isinstance(exc, ConfigError):
        return exc.format(CLI_ORIGIN_LABELS).splitlines()
    if isinstance(exc, WriteError):
        return [f"--out: {exc}"]
    if isinstance(exc, KeyError) and exc.args:
        message = str(exc.args[0])  # str(KeyError) would add quotes around the message
    elif isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        message = f"{exc.filename}: {exc.strerror}"
    else:
        message = str(exc)
    return [message.replace("\n", "; ")]


class ConfigProblems(ValueError):
    """Raised by cross-field validation; carries ``(field_path, message)`` pairs."""

    def __init__(self, problems: list[tuple[str, str]]) -> None:
        self.problems = problems
        super().__init__("\n".join(f"{p}: {m}" for p, m in problems))


_UNION_TAGS = {"spawn", "despawn", "exit", "random", "circle", "segment", "polygon"}


def _clean_loc(loc: tuple[int | str, ...]) -> tuple[int | str, ...]:
    """Drop the discriminator tags pydantic inserts into the locations of union members."""
    out: list[int | str] = []
    for k, item in enumerate(loc):
        if isinstance(item, str):
            if k > 0 and isinstance(loc[k - 1], int) and item in _UNION_TAGS:
                continue
            if k == 1 and loc[0] == "agents" and item in ("list", "lattice"):
                continue
        out.append(item)
    return tuple(out)


def format_loc(loc: Sequence[int | str]) -> str:
    """A pydantic location as a YAML field path: list indices in brackets, keys joined by dots.

    >>> format_loc(("agents", 2, "position"))
    'agents[2].position'
    >>> format_loc(("world", "arena", "width"))
    'world.arena.width'
    """
    text = ""
    for item in loc:
        if isinstance(item, int):
            text += f"[{item}]"
        else:
            text += f".{item}" if text else str(item)
    return text


def _expand(annotation: Any) -> list[Any]:
    """Leaf types of an annotation: Annotated and unions unwrapped."""
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _expand(typing.get_args(annotation)[0])
    if origin is Union or origin is types.UnionType:
        return [leaf for arg in typing.get_args(annotation) for leaf in _expand(arg)]
    return [annotation]


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _fields_at(root: type[BaseModel], loc: Sequence[int | str]) -> list[str]:
    """Field names of the model(s) at ``loc`` (a cleaned location), best effort."""
    current: list[Any] = [root]
    for item in loc:
        nxt: list[Any] = []
        for ann in current:
            for leaf in _expand(ann):
                if isinstance(item, str) and _is_model(leaf) and item in leaf.model_fields:
                    nxt.append(leaf.model_fields[item].annotation)
                elif isinstance(item, int) and typing.get_origin(leaf) in (list, tuple):
                    nxt.extend(typing.get_args(leaf))
        current = nxt
    names: list[str] = []
    for ann in current:
        for leaf in _expand(ann):
            if _is_model(leaf):
                names += [n for n in leaf.model_fields if n not in names]
    return names


def problems_from(exc: ValidationError, root: type[BaseModel]) -> list[tuple[str, str]]:
    """Pydantic's errors as ``(field_path, message)`` pairs: union tags dropped from paths,
    unknown keys with a did-you-mean among the fields of ``root`` at that path, and the
    offending value quoted."""
    problems: list[tuple[str, str]] = []
    for err in exc.errors():
        ctx = err.get("ctx") or {}
        if isinstance(ctx.get("error"), ConfigProblems):  # paths relative to the model that raised
            prefix = format_loc(_clean_loc(tuple(err["loc"])))
            problems += [(".".join(filter(None, (prefix, p))), m) for p, m in ctx["error"].problems]
            continue
        loc = _clean_loc(tuple(err["loc"]))
        kind, msg = err["type"], err["msg"]
        if kind == "extra_forbidden":
            msg = "unknown key"
            close = difflib.get_close_matches(str(loc[-1]), _fields_at(root, loc[:-1]), n=1)
            if close:
                msg += f" (did you mean {close[0]!r}?)"
        elif kind == "missing":
            msg = "missing required field"
        elif kind == "union_tag_invalid":
            loc = (*loc, "type")
            msg = f"unknown type {ctx.get('tag')!r} (expected one of {ctx.get('expected_tags')})"
        elif kind == "union_tag_not_found":
            loc = (*loc, "type")
            msg = "missing 'type'"
        else:
            for prefix in ("Value error, ", "Assertion failed, "):
                msg = msg.removeprefix(prefix)
            value = err.get("input")
            if isinstance(value, (str, int, float, bool)) or value is None:
                msg += f" (got {value!r})"
        problems.append((format_loc(loc), msg))
    return problems
