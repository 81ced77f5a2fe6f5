"""Cross-references in the docstrings, resolved as a reader would, and checked.

The docstrings were written for ``help()`` as much as for the site, and often name a class of
another module by its bare name (``:class:`LearnerVectorEnv```). A reference that Sphinx's own
rules cannot resolve is resolved here when exactly one documented object of ``formation_env``
or ``baselines`` has that name (or dotted tail), or, for a name a package re-exports
(``baselines.ThesisController``), when exactly one object inside that package has its last
part; one that still matches nothing fails the build under ``nitpicky``. References to other libraries (the standard library, numpy, Gymnasium,
pydantic, ...) are not checked: the build is offline and has no inventories of theirs.
"""

from __future__ import annotations

import re

from docutils import nodes
from sphinx.addnodes import pending_xref
from sphinx.application import Sphinx
from sphinx.environment import BuildEnvironment
from sphinx.util.nodes import make_refnode

OWN = ("formation_env", "baselines")

#: What a signature's type or a docstring may name from elsewhere (roots of dotted names).
EXTERNAL_ROOTS = {
    "annotated_types",
    "collections",
    "concurrent",
    "contextlib",
    "dataclasses",
    "enum",
    "functools",
    "gymnasium",
    "imageio",
    "io",
    "json",
    "logging",
    "matplotlib",
    "multiprocessing",
    "np",
    "numba",
    "numpy",
    "os",
    "pathlib",
    "pettingzoo",
    "pydantic",
    "pygame",
    "pymunk",
    "ray",
    "re",
    "scipy",
    "signal",
    "stable_baselines3",
    "subprocess",
    "supersuit",
    "threading",
    "torch",
    "torchrl",
    "types",
    "typing",
    "typing_extensions",
    "yaml",
    "argparse",
    "abc",
    "random",
    "datetime",
}
#: Builtins and short names of other libraries' types seen in signatures.
EXTERNAL_NAMES = {
    "Path",
    "PathLike",
    "Any",
    "Callable",
    "Iterable",
    "Iterator",
    "Mapping",
    "Sequence",
    "Generator",
    "Literal",
    "Annotated",
    "TypeVar",
    "Self",
    "ndarray",
    "NDArray",
    "ArrayLike",
    "DTypeLike",
    "BaseModel",
    "ConfigDict",
    "FieldInfo",
    "Field",
    "PPO",
    "SAC",
    "VecEnv",
    "ParallelEnv",
    "AECEnv",
    "Env",
    "Space",
    "Box",
    "Discrete",
    "Module",
    "Tensor",
    "MultiAgentEnv",
    "ValidationError",
    "Namespace",
    "ArgumentParser",
    "PyTree",
    "NoneType",
    "ellipsis",
}
#: Shapes and units that napoleon reads as the type of a property ("(T, N) bool: ...").
SHAPES_AND_UNITS = {"T", "N", "M", "K", "G", "m", "s", "rad", "px"}


def _external(target: str) -> bool:
    root = target.lstrip("~.").split(".", 1)[0]
    if root in EXTERNAL_ROOTS or root in EXTERNAL_NAMES or target in SHAPES_AND_UNITS:
        return True
    # Anything that is not a Python name is an artefact of a rendered annotation (``ge=0``).
    return not re.fullmatch(r"[A-Za-z_][\\w.]*", target.lstrip("~."))


def resolve_short(app: Sphinx, env: BuildEnvironment, node: pending_xref, contnode: nodes.Element):
    """Resolve a bare or partly qualified name to the one object of ours that it names."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    domain = env.get_domain("py")
    ours = [
        (name, obj)
        for name, obj in domain.objects.items()
        if name.split(".", 1)[0] in OWN and not obj.aliased
    ]
    tail = "." + target
    matches = [(name, obj) for name, obj in ours if name.endswith(tail)]
    if not matches and "." in target:
        # A name re-exported by a package (``baselines.ThesisController``): the one object of
        # that last name defined inside the package.
        package, _, last = target.rpartition(".")
        matches = [(n, o) for n, o in ours if n.startswith(package + ".") and n.endswith("." + last)]
    if len(matches) != 1:
        return None
    name, obj = matches[0]
    return make_refnode(app.builder, node["refdoc"], obj.docname, obj.node_id, contnode, name)


def keep_quiet_on_external(app: Sphinx, domain, node: pending_xref) -> bool | None:
    """Suppress the warning for references to other libraries; ours still warn."""
    if node.get("refdomain") == "py" and _external(node["reftarget"]):
        return True
    return None


def setup(app: Sphinx) -> dict:
    app.connect("missing-reference", resolve_short)
    app.connect("warn-missing-reference", keep_quiet_on_external)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
