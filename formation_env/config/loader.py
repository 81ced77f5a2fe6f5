"""Loading scenarios: shipped configs by name, YAML files, dicts, section keywords and dotted
overrides, validated into a :class:`~formation_env.config.scenario.ScenarioConfig`.

``load_config(config=None, /, *, overrides=(), **sections)``: ``config`` is a path to a
``.yaml``/``.yml`` file, the name of a shipped config, a dict, or a :class:`ScenarioConfig`;
``None`` means :data:`DEFAULT_CONFIG`. Each keyword is a top-level section deep-merged over it;
``overrides`` are CLI-style ``key=value`` assignments whose values are YAML, applied last.

Shipped configs are named by their path under ``configs/`` without suffix
(``"thesis/basic_4"``, the keys of :func:`list_configs`), which is always accepted; a bare stem
(``"basic_4"``) or file name (``"basic_4.yaml"``) only while exactly one shipped file has that
stem, otherwise the :class:`ConfigError` lists every candidate's relative name. A file without
``name`` is named after its stem; a dict without one is ``"custom"`` (the schema default).

Errors name their origin: a problem at, inside or around a value that a keyword section or an
override set is prefixed with it (``override lidar.rays=abc: lidar.rays: Input should be a
valid integer ...``, ``keyword lidar: lidar.noise: unknown key ...``), and when every problem
has such an origin the file is mentioned as the base (``(basic_4.yaml with overrides)``), not
as the culprit. Malformed overrides (no ``=``, a bad key, invalid YAML, an index out of range)
are reported the same way.
"""

from __future__ import annotations

import copy
import difflib
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from formation_env.config.errors import ConfigError, Origin, format_loc, problems_from
from formation_env.config.scenario import ScenarioConfig
from formation_env.config.validation import check_identities_raw

__all__ = ["CONFIG_DIR", "DEFAULT_CONFIG", "TRAIN_FOLDER", "list_configs", "load_config", "load_yaml_model"]

#: Directory searched for shipped configs by name: the repository's ``configs/``
#: (``formation_env/_configs`` links to it, and wheels carry a copy there).
CONFIG_DIR: Path = (Path(__file__).resolve().parent.parent / "_configs").resolve()
#: Relative config paths are also tried from here (a source checkout's top level).
_CHECKOUT_ROOT: Path = Path(__file__).resolve().parent.parent.parent
#: Config used when ``load_config`` gets no ``config``.
DEFAULT_CONFIG = "thesis/basic_4"
#: Folder of ``configs/`` holding training material (learner tasks in ``train/tasks/``, train
#: configs of ``baselines.learned``), not scenarios: :func:`list_configs` leaves it out.
TRAIN_FOLDER = "train"


def _relative_name(path: Path) -> str:
    """A shipped file's name relative to :data:`CONFIG_DIR`, without suffix: ``thesis/basic_4``."""
    return path.relative_to(CONFIG_DIR).with_suffix("").as_posix()


def _shipped_files(folder: str | None = None, nested: bool = True) -> list[Path]:
    """Shipped ``.yaml``/``.yml`` files, sorted by folder, then stem: the scenarios (everything
    outside :data:`TRAIN_FOLDER`) when ``folder`` is None, else those under ``configs/<folder>/``
    (with ``nested=False`` only those directly in it, not in its subfolders)."""
    if not CONFIG_DIR.is_dir():
        return []
    root = CONFIG_DIR if folder is None else CONFIG_DIR / folder
    found = root.rglob("*") if nested else root.glob("*")
    files = [p for p in found if p.suffix in (".yaml", ".yml") and p.is_file()]
    if folder is None:
        files = [p for p in files if (CONFIG_DIR / TRAIN_FOLDER) not in p.parents]
    return sorted(files, key=lambda p: (p.parent.relative_to(CONFIG_DIR).as_posix(), p.stem, p.suffix))


def list_configs(folder: str | None = None) -> dict[str, Path]:
    """Shipped scenario configs under :data:`CONFIG_DIR` as ``{relative_name: path}``
    (``configs/train/`` holds no scenarios and is left out).

    The relative name is the file's path under ``configs/`` without suffix
    (``thesis/basic_4``); :func:`load_config` always accepts it, and the bare stem
    (``basic_4``) too while exactly one shipped file has that stem. Entries are grouped by
    folder: sorted by folder, then stem.

    Args:
        folder: only the configs under ``configs/<folder>/`` (``"thesis"``); ``None``: all.

    Raises:
        ConfigError: ``folder`` is not a folder of :data:`CONFIG_DIR`.
    """
    files = _shipped_files()
    if folder is not None:
        folder = folder.strip("/")
        if not (CONFIG_DIR / folder).is_dir():
            known = sorted({p.parent.relative_to(CONFIG_DIR).as_posix() for p in files})
            raise ConfigError(f"no config folder {folder!r} (folders: {', '.join(known) or 'none'})")
        files = [p for p in files if (CONFIG_DIR / folder) in p.parents]
    return {_relative_name(p): p for p in files}


def _resolve_name(name: str, files: list[Path] | None = None) -> Path | None:
    """The shipped file called ``name`` (a relative name, or a stem only one file has) among
    ``files`` (default: the scenarios).

    Returns ``None`` when no shipped file has that name.

    Raises:
        ConfigError: a bare stem that several shipped files share (the message lists them).
    """
    files = _shipped_files() if files is None else files
    matches = [p for p in files if _relative_name(p) == name]
    if not matches and "/" not in name:
        matches = [p for p in files if p.stem == name]
    if len(matches) > 1:
        listed = ", ".join(_relative_name(p) for p in matches)
        raise ConfigError(
            f"config name {name!r} is ambiguous: several shipped configs have it ({listed}); "
            "use one of these relative names"
        )
    return matches[0] if matches else None


def _resolve_file(config: str | Path, files: list[Path] | None = None, kind: str = "scenario config") -> Path:
    """The file ``config`` names: a path (also tried from the checkout root), else a shipped
    name among ``files`` (default: the scenarios)."""
    path = Path(config).expanduser()
    is_path = isinstance(config, Path) or path.suffix in (".yaml", ".yml") or path.is_file()
    if is_path:
        candidates = [path]
        if not path.is_absolute():
            candidates.append(_CHECKOUT_ROOT / path)
        for candidate in candidates:
            if candidate.is_file():
                return candidate
        shipped = None if path.is_absolute() else _resolve_name(path.with_suffix("").as_posix(), files)
        if shipped is None:  # "basic_4.yaml": a shipped config's file name
            raise ConfigError("file not found", source=config, kind=kind)
        return shipped
    name = str(config).strip("/")
    shipped = _resolve_name(name, files)
    if shipped is None:
        names = _listed_names(files)
        close = difflib.get_close_matches(name, names, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        available = ", ".join(names) or "none"
        raise ConfigError(
            f"unknown config {name!r}: not a file and not a shipped config name "
            f"({hint}available: {available})",
            kind=kind,
        )
    return shipped


def _listed_names(files: list[Path] | None) -> list[str]:
    """The names an unknown-name message offers: the scenarios' relative names (``files``
    None), else the stems of ``files`` while no two share one (``join_near``, as typed)."""
    if files is None:
        return list(list_configs())
    stems = [p.stem for p in files]
    return stems if len(set(stems)) == len(stems) else [_relative_name(p) for p in files]


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read config file: {exc.strerror or exc}", source=path) from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"not a YAML text file: byte 0x{exc.object[exc.start]:02x} at offset {exc.start} is not UTF-8 "
            "(a binary file?)",
            source=path,
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise ConfigError(f"YAML syntax error: {detail}", source=path) from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"top level must be a mapping of sections, got {type(data).__name__}", source=path)
    return data


def _to_plain(value: Any) -> Any:
    """Deep copy with pydantic models dumped to dicts."""
    if isinstance(value, BaseModel):
        return value.model_dump()
    if isinstance(value, Mapping):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    return copy.deepcopy(value)


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` merged into a copy of ``base``: mappings recursively, anything else replaced."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(dict(out[key]), value)
        else:
            out[key] = _to_plain(value)
    return out


_KEY_RE = re.compile(r"[A-Za-z_]\w*|\[-?\d+\]|\d+")
_KEY_FULL_RE = re.compile(r"^[A-Za-z_]\w*(\[-?\d+\])*(\.([A-Za-z_]\w*|\d+)(\[-?\d+\])*)*$")


def _override_error(text: str, message: str) -> ConfigError:
    """A problem of override ``text`` itself (its syntax, or a path the config does not have)."""
    return ConfigError([("", message)], origins=[[("override", text)]])


def _parse_override(text: str) -> tuple[list[int | str], Any]:
    """``"agents[0].distance=1.0"`` -> ``(["agents", 0, "distance"], 1.0)``."""
    if not isinstance(text, str) or "=" not in text:
        raise _override_error(str(text), "expected key=value, e.g. world.max_time=30")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not _KEY_FULL_RE.match(key):
        raise _override_error(
            text,
            f"bad key {key!r} (expected dotted names with optional [index], e.g. agents[0].distance)",
        )
    tokens: list[int | str] = []
    for tok in _KEY_RE.findall(key):
        if tok.startswith("["):
            tokens.append(int(tok[1:-1]))
        elif tok.isdigit():
            tokens.append(int(tok))
        else:
            tokens.append(tok)
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise _override_error(text, f"value {raw.strip()!r} is not valid YAML: {detail}") from exc
    return tokens, value


def _apply_override(data: dict[str, Any], text: str) -> list[int | str]:
    """Apply override ``text`` to ``data`` in place; returns the path it replaced.

    That is the assigned key's path (negative indices made positive), or the shallowest
    mapping it had to create on the way (``agents.lattice.n=7`` over a robot list: ``agents``).
    """
    tokens, value = _parse_override(text)
    node: Any = data
    replaced: list[int | str] | None = None
    for depth, tok in enumerate(tokens):
        last = depth == len(tokens) - 1
        where = format_loc(tokens[:depth]) or "the config"
        if isinstance(tok, int):
            if not isinstance(node, list):
                raise _override_error(text, f"{where} is not a list")
            if not -len(node) <= tok < len(node):
                raise _override_error(text, f"index {tok} out of range ({where} has {len(node)} entries)")
            tok = tokens[depth] = tok % len(node)
        elif not isinstance(node, dict):
            raise _override_error(text, f"{where} is not a mapping")
        if last:
            node[tok] = value
            return replaced if replaced is not None else list(tokens)
        child = node[tok] if isinstance(tok, int) else node.get(tok)
        if isinstance(tokens[depth + 1], str) and not isinstance(child, dict):
            # A key path through a scalar, a list or a missing entry makes a new mapping there
            # (so agents.lattice.n=7 turns an explicit robot list into a lattice).
            child = {}
            node[tok] = child
            if replaced is None:
                replaced = list(tokens[: depth + 1])
        node = child
    raise AssertionError("unreachable: an override has at least one key")


def _merged_paths(base: Mapping[str, Any], over: Mapping[str, Any], prefix: list[int | str]) -> list[str]:
    """The paths whose values ``_deep_merge(base, over)`` takes from ``over``."""
    paths = []
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), Mapping):
            paths += _merged_paths(base[key], value, [*prefix, key])
        else:
            paths.append(format_loc([*prefix, key]))
    return paths


def _within(path: str, other: str) -> bool:
    """Whether field path ``path`` is ``other`` or lies inside it (``lidar.rays`` in ``lidar``)."""
    return path == other or path.startswith((f"{other}.", f"{other}["))


class _Provenance:
    """Which override or section keyword set each path of the merged config.

    Later assignments take over the paths under them; a problem at a path is attributed to
    every origin that set that path, a value inside it, or a value containing it.
    """

    def __init__(self) -> None:
        self._owned: list[tuple[str, Origin]] = []

    def assign(self, path: str, origin: Origin) -> None:
        """``origin`` replaced the value at ``path``."""
        self._owned = [(p, o) for p, o in self._owned if not _within(p, path)]
        self._owned.append((path, origin))

    def origins(self, problem_path: str) -> tuple[Origin, ...]:
        """The origins a problem at ``problem_path`` is attributed to (none: the base config)."""
        if not problem_path:
            return ()
        found: list[Origin] = []
        for path, origin in self._owned:
            if (_within(problem_path, path) or _within(path, problem_path)) and origin not in found:
                found.append(origin)
        return tuple(found)


ModelT = TypeVar("ModelT", bound=BaseModel)


def _input_data(
    model: type[BaseModel], config: Any, files: list[Path] | None, kind: str
) -> tuple[dict[str, Any], Path | None]:
    """``(data, source file or None)`` of a config given as a model instance, a mapping, or a
    path / shipped name among ``files`` (None: the scenarios); a file's ``name`` defaults to
    its stem."""
    if isinstance(config, BaseModel):
        return config.model_dump(), None
    if isinstance(config, Mapping):
        return _to_plain(config), None
    if not isinstance(config, (str, Path)):
        what = "a config name" if model is ScenarioConfig else "a name"
        raise ConfigError(
            f"config must be a path, {what}, a dict or a {model.__name__}, got {type(config).__name__}",
            kind=kind,
        )
    source = _resolve_file(config, files, kind=kind)
    try:
        data = _read_yaml(source)
    except ConfigError as exc:
        raise ConfigError(exc.problems, source=source, kind=kind) from None
    if "name" in model.model_fields:
        data.setdefault("name", source.stem)
    return data, source


def _override_and_validate(
    model: type[ModelT],
    data: dict[str, Any],
    overrides: Sequence[str],
    provenance: _Provenance,
    source: Path | None,
    kind: str,
) -> ModelT:
    """Apply ``overrides`` to ``data`` (recording their origin), then validate into ``model``;
    every problem is a :class:`ConfigError` naming its field and origin."""
    for text in overrides:
        try:
            replaced = _apply_override(data, text)
        except ConfigError as exc:
            raise ConfigError(exc.problems, source=source, origins=exc.origins, kind=kind) from None
        provenance.assign(format_loc(replaced), ("override", text))
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = problems_from(exc, model)
        if model is ScenarioConfig:  # the id checks, which field errors would otherwise hide
            seen = set(problems)
            problems += [p for p in check_identities_raw(data) if p not in seen]
        origins = [provenance.origins(path) for path, _ in problems]
        raise ConfigError(problems, source=source, origins=origins, kind=kind) from None


def load_config(
    config: str | Path | Mapping[str, Any] | ScenarioConfig | None = None,
    /,
    *,
    overrides: Sequence[str] = (),
    **sections: Any,
) -> ScenarioConfig:
    """Load and validate a scenario.

    Args:
        config: a ``.yaml``/``.yml`` path (relative paths also tried from the repository root),
            the name of a shipped config (``"thesis/basic_4"``, or the bare stem ``"basic_4"``
            while no other shipped file has it; see :func:`list_configs`), a dict, or a
            :class:`ScenarioConfig`. ``None`` means :data:`DEFAULT_CONFIG`.
        overrides: dotted ``key=value`` assignments (values parsed as YAML), applied last:
            ``"world.max_time=30"``, ``"agents[0].distance=1.0"``, ``"agents.lattice.n=7"``.
        **sections: top-level sections deep-merged over ``config``
            (``lidar={"noise_std": 0.01}``); mappings merge key by key, anything else (lists,
            scalars) replaces.

    Raises:
        ConfigError: the file is missing or not YAML, a name is unknown or ambiguous, a keyword
            is not a section, an override is malformed, or the result fails validation (the
            message lists every problem with its field path).
    """
    if isinstance(overrides, str):
        overrides = (overrides,)
    unknown = [k for k in sections if k not in ScenarioConfig.model_fields]
    if unknown:
        raise ConfigError(
            [
                (k, f"not a config section (sections: {', '.join(ScenarioConfig.model_fields)})")
                for k in unknown
            ]
        )
    if isinstance(config, ScenarioConfig) and not sections and not overrides:
        return config
    data, source = _input_data(
        ScenarioConfig, DEFAULT_CONFIG if config is None else config, None, "scenario config"
    )
    provenance = _Provenance()
    for name, value in sections.items():
        for path in _merged_paths(data, {name: value}, []):
            provenance.assign(path, ("keyword", name))
    data = _deep_merge(data, sections)
    return _override_and_validate(ScenarioConfig, data, overrides, provenance, source, "scenario config")


def load_yaml_model(
    model: type[ModelT],
    config: str | Path | Mapping[str, Any] | BaseModel,
    /,
    *,
    overrides: Sequence[str] = (),
    folder: str,
    kind: str,
    nested: bool = True,
) -> ModelT:
    """Load and validate a non-scenario config (a learner task, a train config) the way
    :func:`load_config` loads scenarios: unknown keys are errors, overrides are dotted
    ``key=value`` (YAML values), and a file without ``name`` is named after its stem.

    Args:
        model: the pydantic model to validate into.
        config: a path, a name shipped under ``configs/<folder>/`` (relative to it, or a bare
            stem only one file there has), a dict, or a ``model`` instance.
        overrides: dotted ``key=value`` assignments applied last.
        folder: where shipped names are looked up, relative to :data:`CONFIG_DIR`.
        kind: what the config is, for messages (``"task config"``).
        nested: shipped names include the files of ``folder``'s subfolders (False: only the
            files directly in it, as the train configs beside ``train/tasks/``).

    Raises:
        ConfigError: unreadable or unknown file, malformed override, failed validation (every
            problem with its field path).
    """
    if isinstance(overrides, str):
        overrides = (overrides,)
    if isinstance(config, model) and not overrides:
        return config
    data, source = _input_data(model, config, _shipped_files(folder, nested), kind)
    return _override_and_validate(model, data, overrides, _Provenance(), source, kind)
