"""How a new user reaches the env: the reference page ``help()`` shows, the registries, and
``python -m`` entry points that print no warnings."""

from __future__ import annotations

import pydoc
import subprocess
import sys
import textwrap

import pytest

import formation_env


@pytest.mark.parametrize(
    "target",
    [formation_env.parallel_env, formation_env.env, formation_env.FormationParallelEnv],
    ids=["parallel_env", "env", "FormationParallelEnv"],
)
def test_help_shows_the_reference_page(target):
    page = pydoc.render_doc(target, renderer=pydoc.plaintext)
    for row in (
        "Agents",
        "Possible agents",
        "Action space",
        "Observation space",
        "State space",
        "Render modes",
    ):
        assert f"{row} " in page, f"help() of {target.__name__} lacks the {row!r} row"
    assert "Infos (ground truth" in page and "render_rays_of" in page


def _fresh_python(source: str) -> subprocess.CompletedProcess:
    """Run ``source`` in a new interpreter (which has not imported formation_env)."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(source)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )


def test_registry_calls_as_the_readme_documents_them():
    result = _fresh_python(
        """
        import sys

        import gymnasium
        import pettingzoo
        from pettingzoo.env_registry.exceptions import NamespaceNotFound

        # PettingZoo cannot find the id before formation_env is imported, and does not import it.
        try:
            pettingzoo.make("parallel", "formation_env/Formation-v0")
        except NamespaceNotFound:
            print("pettingzoo without import: NamespaceNotFound")
        assert "formation_env" not in sys.modules

        # Gymnasium: a plain id imports nothing; "formation_env:..." imports the package first.
        for env_id in ("formation_env/NAME-v0", "formation_env:formation_env/NAME-v0"):
            try:
                gymnasium.make(env_id)
            except gymnasium.error.Error:
                pass
            print(env_id, "imported formation_env:", "formation_env" in sys.modules)

        # After the import, both PettingZoo registrations work, keyword arguments included.
        import formation_env

        env = pettingzoo.make("parallel", "formation_env/Formation-v0", config="extraction")
        env.reset(seed=0)
        print("parallel:", type(env).__name__, env.config.name, len(env.agents))
        aec = pettingzoo.make("aec", "formation_env/Formation-v0")
        aec.reset(seed=0)
        print("aec:", aec.agent_selection)
        """
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "pettingzoo without import: NamespaceNotFound",
        "formation_env/NAME-v0 imported formation_env: False",
        "formation_env:formation_env/NAME-v0 imported formation_env: True",
        "parallel: FormationParallelEnv extraction 4",
        "aec: nexus_1",
    ]


@pytest.mark.parametrize(
    "args",
    [
        ["-m", "formation_env.config"],
        ["-m", "formation_env.config", "configs/thesis/basic_4.yaml"],
        ["-m", "formation_env", "--help"],
    ],
    ids=["config reference", "config validate", "cli help"],
)
def test_python_dash_m_prints_no_warning(args):
    result = subprocess.run(
        [sys.executable, "-W", "error", *args], capture_output=True, text=True, check=False, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "Warning" not in result.stderr and result.stdout
