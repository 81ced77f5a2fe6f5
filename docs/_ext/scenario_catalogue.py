"""Sphinx directive ``scenario-catalogue``: every shipped scenario with what it probes.

Generated at build time from the files themselves, so the page never drifts from them: for
each folder of scenarios under ``configs/``, one list item per scenario with its name, its policy, its ``description`` field, its ``reproduces`` field (the thesis
experiments) and the comment block at the top of the file (the sentence saying what the
scenario probes). Each file is loaded with :func:`formation_env.config.load_config`, so a
scenario that does not validate fails the build.
"""

from __future__ import annotations

from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

from formation_env.config import CONFIG_DIR, load_config

#: The folders in page order, with the sentence introducing each.
FOLDERS = {
    "thesis": "The thesis's experiments (`formation-env reproduce` runs each; each says which figure of the thesis it reproduces).",
    "bench": "The benchmark suite beyond the thesis (`formation-env benchmark --scenarios configs/bench`).",
    "examples": "Small configs exercising one feature each.",
    "train/scenarios": "The shared policy's training and held-out evaluation episodes ([the shared policy](shared-policy.md)); not shipped names: load them by path.",
}


def header_comment(path: Path) -> list[str]:
    """The comment block a scenario file opens with: its running text, then one entry per
    ``- item`` line (an item runs on over the lines after it that are not items)."""
    blocks: list[str] = [""]
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text.startswith("- "):
            blocks.append(text[2:])
        elif text:
            blocks[-1] = f"{blocks[-1]} {text}".strip()
    return [block for block in blocks if block]


def _text(text: str) -> str:
    """One line of Markdown text: whitespace collapsed, ending in a full stop (or a colon)."""
    text = " ".join(text.split())
    return text if not text or text[-1] in ".:?!" else f"{text}."


def scenario_files() -> dict[str, Path]:
    """``{folder/stem: path}`` of every scenario file the catalogue lists, sorted."""
    files = {}
    for folder in FOLDERS:
        for path in sorted((Path(CONFIG_DIR) / folder).glob("*.yaml")):
            files[f"{folder}/{path.stem}"] = path
    return files


def catalogue_markdown() -> str:
    """The catalogue as Markdown: one section and one table per folder."""
    files = scenario_files()
    parts: list[str] = []
    for folder, intro in FOLDERS.items():
        names = [name for name in files if name.rsplit("/", 1)[0] == folder]
        parts += [f"### `{folder}/` ({len(names)} scenarios)", "", intro, ""]
        for name in names:
            cfg = load_config(files[name])
            line = f"* **`{name}`** (policy `{cfg.policy.name}`): {_text(cfg.description)}"
            if cfg.reproduces:
                line += f" *Reproduces* {_text(cfg.reproduces)}"
            comment = header_comment(files[name])
            parts += [line, f"  {_text(comment[0])}" if comment else ""]
            parts += [f"  - {_text(item)}" for item in comment[1:]]
        parts.append("")
    return "\n".join(parts)


class ScenarioCatalogue(SphinxDirective):
    """``{scenario-catalogue}``: the generated catalogue, parsed as the page's own Markdown."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        for path in scenario_files().values():
            self.env.note_dependency(str(path))
        container = nodes.section()
        container.document = self.state.document
        self.state.nested_parse(
            StringList(catalogue_markdown().splitlines(), source="scenario-catalogue"),
            self.content_offset,
            container,
            match_titles=True,
        )
        return container.children


def setup(app: Sphinx) -> dict:
    app.add_directive("scenario-catalogue", ScenarioCatalogue)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
