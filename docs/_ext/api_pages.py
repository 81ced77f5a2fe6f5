"""Write one API page per module of ``formation_env`` and ``baselines`` before the build reads.

The pages go to ``docs/api/generated/`` (not committed): a module added to either package
appears in the reference without editing the docs. ``__main__`` modules are left out (importing
one runs its command line). Members of pydantic models that are schema fields are skipped: the
schema is documented field by field on the scenarios page (``schema_reference``).
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import pydantic
from sphinx.application import Sphinx

PACKAGES = ("formation_env", "baselines")


def module_names(package_name: str) -> list[str]:
    """Every importable module of a package, itself first, ``__main__`` modules left out."""
    package = importlib.import_module(package_name)
    names = [package_name]
    for info in pkgutil.walk_packages(package.__path__, prefix=f"{package_name}."):
        if info.name.rsplit(".", 1)[-1] != "__main__":
            names.append(info.name)
    return sorted(names)


def _page(name: str) -> str:
    title = f"``{name}``"
    return f"{title}\n{'=' * len(title)}\n\n.. automodule:: {name}\n"


def write_pages(app: Sphinx) -> None:
    """Write ``api/generated/<module>.rst`` and one index per package; keep unchanged files."""
    out = Path(app.srcdir) / "api" / "generated"
    out.mkdir(parents=True, exist_ok=True)
    wanted: dict[Path, str] = {}
    for package in PACKAGES:
        names = module_names(package)
        for name in names:
            wanted[out / f"{name}.rst"] = _page(name)
        entries = "\n".join(f"   {name}" for name in names)
        title = f"``{package}``"
        wanted[out / f"index_{package}.rst"] = (
            f"{title}\n{'=' * len(title)}\n\n.. toctree::\n   :maxdepth: 1\n\n{entries}\n"
        )
    for path, text in wanted.items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    for path in out.glob("*.rst"):
        if path not in wanted:
            path.unlink()


def readable_signature(app, what, name, obj, options, signature, return_annotation):
    """A pydantic model's signature is every schema field with its validators: show none (the
    fields are in the scenarios page's schema reference and in the class's own docstring).
    Defaults shown as ``<...>`` reprs become ``...``."""
    if what == "class" and isinstance(obj, type) and issubclass(obj, pydantic.BaseModel):
        return "(**fields)", None
    if signature and "<" in signature:
        # A default Python cannot read back (a dataclass's ``<factory>``) makes Sphinx print the
        # whole signature raw; ``...`` reads, so its annotations become links.
        return re.sub(r"<[^<>]*>", "...", signature), return_annotation
    return None


def config_docstring(app, what, name, obj, options, lines):
    """``formation_env.config``'s docstring ends in the generated schema tables (Markdown, for
    ``help()``); on the site they are on the scenarios page instead."""
    if what == "module" and name == "formation_env.config" and "Schema reference" in lines:
        del lines[lines.index("Schema reference") :]
        lines += [
            "Schema reference",
            "----------------",
            "",
            "The tables are on the page :doc:`/scenarios`.",
            "",
        ]


def skip_aliases(app, what, name, obj, skip, options):
    """``formation_env.env`` is both a module (the reference page) and the AEC factory that
    shares its docstring; the module's page documents it, so the factory is not listed twice."""
    if what == "module" and name == "env" and getattr(obj, "__module__", "") == "formation_env":
        return True
    return None


def setup(app: Sphinx) -> dict:
    app.connect("autodoc-skip-member", skip_aliases)
    app.connect("builder-inited", write_pages)
    app.connect("autodoc-process-signature", readable_signature)
    app.connect("autodoc-process-docstring", config_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
