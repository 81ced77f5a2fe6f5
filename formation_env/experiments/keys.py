"""Input keys of results: is a finished result still the result of the inputs at hand?

A result (a directory written by :func:`formation_env.experiments.runner.run_experiment`, a
cell of a benchmark sweep) is **up to date** when it was produced from the same inputs as the
run about to be made. :func:`result_key` hashes those inputs into a :class:`ResultKey`; the key
and its parts, readable, are stored in the result as ``key.json`` (:func:`write_key`), and
:func:`key_status` compares a stored key with a fresh one and says what changed.

What is hashed
--------------
The key is the SHA-256 (hex) of the canonical JSON (keys sorted, no whitespace, ASCII only,
no NaN) of these parts::

    {"key_version": 2,
     "scenario": the resolved config, ScenarioConfig.model_dump(mode="json"), without "policy",
     "policy":   {"name": the policy spec, "options": its keyword options,
                  "models": {model path: SHA-256 of the file}   (only for specs with a model)},
     "seed":     the episode seed used (the one given, else the config's seed),
     "code":     {"formation_env": {"version": ..., "source_sha256": ...},
                  "<the policy's package>": {"version": ..., "source_sha256": ...},
                  "numpy": version, "pymunk": version,
                  "stable-baselines3": version, "torch": version   (only with a model)}}

* ``scenario`` is everything the environment reads. The config's ``policy`` section is left
  out because it only names the default policy, which ``policy`` holds as actually used.
* ``source_sha256`` of a package (:func:`source_digest`) covers every ``*.py`` file under the
  package's folder, in order of their POSIX paths relative to that folder, each hashed as
  ``path NUL bytes NUL``; ``__pycache__`` and symbolic links (``formation_env/_configs``) are
  skipped. For ``formation_env`` the modules that only orchestrate or present results and
  never compute an episode are left out (:data:`NOT_RESULT_CODE`: the command line, the
  drawings, the library adapters, report writers, the sweep's scheduling), so editing a
  report's wording or adding an adapter keeps every result up to date. A policy's package
  may list its own such modules as ``NOT_RESULT_CODE`` (``baselines`` lists its training
  code: retraining code is not acting code). Editing any module of the environment or of the policy's package (for the shipped
  policies ``baselines``, e.g. its thesis controller) changes the key; moving the checkout
  does not.
* The policy's package is the top-level package of its entry point's module
  (:mod:`formation_env.policies`; a model path is built by the ``learned`` entry, a role
  mapping ``MODEL@ROLE+REST`` by the entries of both parts); versions are those of the
  installed distributions (``"unknown"`` when not installed). numpy and pymunk are the
  libraries the numbers come from.
* ``models`` holds the SHA-256 of every model file the spec loads (:func:`file_digest`), so a
  retrained model invalidates the results made with the old one; the path is kept as given in
  the spec (it is part of the name), so moving a model also changes the key. A shipped model
  (``learned:formation``) is named by that spec, not by where the package is installed.

Not hashed, on purpose: where the result is written and where the config file lives (only its
resolved content counts), the progress-bar and replay options (they shape outputs, not
results), the LIDAR kernel (compiled or numpy: an implementation choice, both checked against
pymunk within 1e-9 m), the machine, the wall clock, the Python version and ``PYTHONHASHSEED``. The key is therefore the same in every
process and for every output location.

>>> from formation_env.config import load_config
>>> key = result_key(load_config("basic_4"), "thesis", {}, None)
>>> len(key.digest), key.parts["seed"], key.parts["policy"]
(64, 0, {'name': 'thesis', 'options': {}})
>>> key_status_of(key, key).up_to_date
True
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import os
from dataclasses import dataclass
from functools import cache
from importlib.metadata import PackageNotFoundError, packages_distributions, version
from pathlib import Path
from typing import Any

from formation_env.config import ScenarioConfig
from formation_env.policies import PolicyPart, policy_names, policy_parts, registered_policies
from formation_env.util.atomic import write_text_atomic

__all__ = [
    "KEY_FILE",
    "KEY_VERSION",
    "NOT_RESULT_CODE",
    "KeyStatus",
    "ResultKey",
    "file_digest",
    "key_status",
    "key_status_of",
    "read_key",
    "result_key",
    "source_digest",
    "write_key",
]

#: File name of the stored key inside a result directory.
KEY_FILE = "key.json"
#: Version of the key's layout; changing what is hashed bumps it (and reruns everything).
KEY_VERSION = 2
#: Paths under ``formation_env/`` (files, or folders ending in ``/``) outside the key's code
#: hash: they schedule, draw or write results but never change an episode or its metrics.
NOT_RESULT_CODE = (
    "__main__.py",
    "cli.py",
    "viz/",
    "integrations/",
    "experiments/keys.py",
    "experiments/progress.py",
    "experiments/report.py",
    "experiments/reproduce.py",
    "experiments/scan.py",
    "experiments/warmup.py",
    "experiments/benchmark/__init__.py",
    "experiments/benchmark/plan.py",
    "experiments/benchmark/report.py",
    "experiments/benchmark/stats.py",
    "experiments/benchmark/sweep.py",
)
_ENV_PACKAGE = "formation_env"
_DEPENDENCIES = ("numpy", "pymunk")
#: Libraries a trained model's actions also come from (keyed only for specs with a model).
_MODEL_DEPENDENCIES = ("stable-baselines3", "torch")


def _canonical(parts: dict[str, Any]) -> str:
    return json.dumps(parts, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


@dataclass(frozen=True)
class ResultKey:
    """The hash of a result's inputs and the inputs themselves (see the module docstring).

    Attributes:
        digest: SHA-256 hex of the canonical JSON of ``parts``.
        parts: ``key_version``, ``scenario``, ``policy``, ``seed`` and ``code``.
    """

    digest: str
    parts: dict[str, Any]

    @classmethod
    def of(cls, parts: dict[str, Any]) -> ResultKey:
        """The key of ``parts`` (JSON-serializable, no NaN)."""
        return cls(hashlib.sha256(_canonical(parts).encode("ascii")).hexdigest(), parts)

    def to_json(self) -> str:
        """The text of ``key.json``: ``{"key": digest, "parts": parts}``, indented."""
        return json.dumps({"key": self.digest, "parts": self.parts}, indent=2, sort_keys=True) + "\n"


def source_digest(folder: Path, exclude: tuple[str, ...] = ()) -> str:
    """SHA-256 hex of the ``*.py`` files under ``folder`` (or of one file), by relative path.

    Files are taken in order of their POSIX paths relative to ``folder``, each hashed as
    ``path NUL bytes NUL``; ``__pycache__`` and symbolic links are skipped, so the digest
    depends on the sources only, not on where the folder is. ``exclude``: relative paths of
    files, or of folders when they end in ``/``, to leave out.
    """
    folder = Path(folder)
    if folder.is_file():
        files = [(folder.name, folder)]
    else:
        files = []
        for root, dirs, names in os.walk(folder):
            dirs[:] = [d for d in dirs if d != "__pycache__" and not Path(root, d).is_symlink()]
            for name in names:
                path = Path(root, name)
                if name.endswith(".py") and not path.is_symlink():
                    files.append((path.relative_to(folder).as_posix(), path))

    def excluded(rel: str) -> bool:
        return any(rel == e or (e.endswith("/") and rel.startswith(e)) for e in exclude)

    h = hashlib.sha256()
    for rel, path in sorted(f for f in files if not excluded(f[0])):
        h.update(rel.encode("utf-8") + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def _version(distribution: str) -> str:
    try:
        return version(distribution)
    except PackageNotFoundError:
        return "unknown"


def _package_code(package: str) -> dict[str, str]:
    """``{"version", "source_sha256"}`` of an importable top-level package."""
    release, digest = _package_code_cached(package)
    return {"version": release, "source_sha256": digest}


@cache
def _package_code_cached(package: str) -> tuple[str, str]:
    """(version, source digest) of ``package``, computed once per process."""
    spec = importlib.util.find_spec(package)
    if spec is None:
        raise ValueError(f"package {package!r}: not importable, so its sources cannot be keyed")
    if spec.submodule_search_locations:
        source = Path(next(iter(spec.submodule_search_locations)))
    elif spec.origin:
        source = Path(spec.origin)
    else:
        raise ValueError(f"package {package!r}: has no source files to key")
    release = _release(package)
    if package == _ENV_PACKAGE:
        exclude = NOT_RESULT_CODE
    else:  # a policy package may name its own modules that never act (training code)
        exclude = tuple(getattr(importlib.import_module(package), "NOT_RESULT_CODE", ()))
    return release, source_digest(source, exclude)


def _release(package: str) -> str:
    """The installed version of the distribution that ships top-level ``package``.

    Looked up first through the policy entry points (each knows its distribution) and the
    package's own name, and only then through ``packages_distributions()``, which reads the
    metadata of every installed distribution (half a second with torch and ray installed).
    """
    for entry in registered_policies().values():
        if entry.module.split(".")[0] == package and entry.dist is not None:
            return entry.dist.version
    for name in (package, package.replace("_", "-")):
        try:
            return version(name)
        except PackageNotFoundError:
            continue
    distributions = packages_distributions().get(package, [])
    return _version(distributions[0]) if distributions else "unknown"


def _entry_package(entry_name: str) -> str:
    """Top-level package of the entry point registered as ``entry_name``."""
    entry = registered_policies().get(entry_name)
    if entry is not None:
        return entry.module.split(".")[0]
    raise ValueError(f"unknown policy {entry_name!r}; known policies: {', '.join(policy_names())}")


def file_digest(path: Path) -> str:
    """SHA-256 hex of the bytes of ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _model_digests(policy: str, parts: list[PolicyPart]) -> dict[str, str]:
    """``{model path as given: sha256}`` of the model files a policy spec loads."""
    digests = {}
    for part in parts:
        if part.model is None:
            continue
        try:
            digests[part.model_label] = file_digest(part.model)
        except OSError as exc:
            raise ValueError(
                f"policy {policy!r}: model {part.model} cannot be read ({exc.strerror or exc})"
            ) from None
    return digests


def result_key(
    config: ScenarioConfig, policy: str, policy_options: dict[str, Any], seed: int | None
) -> ResultKey:
    """The key of running ``policy`` (with ``policy_options``) on ``config`` with ``seed``.

    Args:
        config: the resolved scenario.
        policy: a policy spec (:mod:`formation_env.policies`): a registered name, a model
            path or a role mapping.
        policy_options: the policy's keyword options, as passed to its factory.
        seed: the episode seed; None = ``config.seed`` (what the episode then uses).

    Raises:
        ValueError: ``policy`` is not registered nor a model path, a model file cannot be
            read, or an option is not JSON-serializable.
    """
    scenario = config.model_dump(mode="json")
    scenario.pop("policy", None)
    parts_of_policy = policy_parts(policy, policy_options)
    code: dict[str, Any] = {_ENV_PACKAGE: _package_code(_ENV_PACKAGE)}
    for part in parts_of_policy:
        package = _entry_package(part.entry)
        code[package] = _package_code(package)
    code.update({name: _version(name) for name in _DEPENDENCIES})
    models = _model_digests(policy, parts_of_policy)
    if models:  # a model's actions are computed by torch through stable-baselines3
        code.update({name: _version(name) for name in _MODEL_DEPENDENCIES})
    try:
        options = json.loads(json.dumps(dict(policy_options), sort_keys=True, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"policy {policy!r}: options {policy_options!r} cannot be keyed: {exc}") from None
    policy_part: dict[str, Any] = {"name": policy, "options": options}
    if models:
        policy_part["models"] = models
    parts = {
        "key_version": KEY_VERSION,
        "scenario": scenario,
        "policy": policy_part,
        "seed": config.seed if seed is None else int(seed),
        "code": code,
    }
    return ResultKey.of(parts)


def write_key(directory: Path, key: ResultKey) -> Path:
    """Write ``key`` as ``directory/key.json`` (atomically); returns the path."""
    path = Path(directory) / KEY_FILE
    write_text_atomic(path, key.to_json())
    return path


def read_key(directory: Path) -> ResultKey | None:
    """The key stored in ``directory``; None if there is none or it cannot be read."""
    try:
        data = json.loads((Path(directory) / KEY_FILE).read_text())
        return ResultKey(str(data["key"]), dict(data["parts"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


@dataclass(frozen=True)
class KeyStatus:
    """How a stored result relates to the inputs at hand.

    Attributes:
        up_to_date: the stored key equals the fresh one.
        reason: why not, in words (``"config and seed changed since the last run"``,
            ``"no input key (made by an older version)"``); empty when up to date.
    """

    up_to_date: bool
    reason: str = ""


#: Words for each part of the key, in the order a reason lists them.
_PART_WORDS = (
    ("key_version", "the key layout"),
    ("scenario", "config"),
    ("policy.name", "policy"),
    ("policy.options", "policy options"),
    ("policy.models", "model"),
    ("seed", "seed"),
    ("code", "code"),
)


def _part(parts: dict[str, Any], dotted: str) -> Any:
    value: Any = parts
    for name in dotted.split("."):
        value = value.get(name) if isinstance(value, dict) else None
    return value


def _join(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def key_status_of(stored: ResultKey | None, fresh: ResultKey) -> KeyStatus:
    """Compare a stored key (None: there is none) with the fresh key of the inputs at hand."""
    if stored is None:
        return KeyStatus(False, "no input key (made by an older version)")
    if stored.digest == fresh.digest:
        return KeyStatus(True)
    changed = [words for name, words in _PART_WORDS if _part(stored.parts, name) != _part(fresh.parts, name)]
    if "code" in changed:
        old, new = stored.parts.get("code") or {}, fresh.parts["code"]
        which = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        changed[changed.index("code")] = f"code ({', '.join(which)})"
    if not changed:  # same parts, different digest: the stored file was edited by hand
        changed = ["the stored key"]
    return KeyStatus(False, f"{_join(changed)} changed since the last run")


def key_status(directory: Path, fresh: ResultKey) -> KeyStatus:
    """:func:`key_status_of` the key stored in ``directory`` and ``fresh``."""
    return key_status_of(read_key(directory), fresh)
