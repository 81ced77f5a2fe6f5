"""The batched, compiled thesis controller against the per-agent reference (same commands, bit
for bit): whole episodes, random scans, the array API's slots and memory, errors, fallback."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import formation_env
from baselines import ReferenceThesisController, ThesisController
from baselines.thesis import batched, kernels
from formation_env.sim.compiled import max_threads, parallel_usable, run_parallel
from formation_env.vector import FormationVectorEnv

G = 360
COMPILED = kernels.COMPILED
needs_numba = pytest.mark.skipif(not COMPILED, reason="needs numba for the compiled side")

#: (name, options) of every controller variant: both perceptions, both estimators and the
#: appendix estimator's quirk flags.
VARIANTS = {
    "thesis": {},
    "robust": {"perception": "robust"},
    "thesis_nodeadzone": {"v_min": 0.0},
    "appendix": {"estimator": "appendix"},
    "appendix_fixed": {
        "estimator": "appendix",
        "estimator_options": {"reset_each_scan": False, "transpose_bug": False, "line19_bug": False},
    },
    "appendix_persist": {"estimator": "appendix", "estimator_options": {"reset_each_scan": False}},
    "corrected": {"estimator": "corrected", "c2": 0.5},
    "robust_corrected": {"perception": "robust", "estimator": "corrected", "c2": 2.9},
    "robust_appendix": {"perception": "robust", "estimator": "appendix"},
}


def _pair(env, options, **fast):
    """A compiled controller and a reference one for ``env``, both reset."""
    a = ThesisController.from_env(env, **options, **fast)
    b = ReferenceThesisController.from_env(env, **options)
    a.reset(0)
    b.reset(0)
    return a, b


def _assert_same(fast: dict, ref: dict, where: str) -> None:
    assert list(fast) == list(ref), where
    for name in ref:
        assert fast[name].dtype == np.float32 and fast[name].shape == (2,), where
        assert np.array_equal(fast[name], ref[name]), f"{where} {name}: {fast[name]} != {ref[name]}"


def _episode(config, options, seed=0, check_records=False, **sections):
    """Drive one whole episode with the reference controller; the compiled one must give the
    same command on every scan. Returns how many commands were compared."""
    env = formation_env.parallel_env(config, **sections)
    obs, _ = env.reset(seed=seed)
    fast, ref = _pair(env, options)
    compared = step = 0
    while env.agents:
        ref_actions = ref.act(obs)
        _assert_same(fast.act(obs), ref_actions, f"{config} {options} step {step}")
        if check_records:
            _assert_same_records(fast, ref)
        compared += len(ref_actions)
        obs, *_ = env.step(ref_actions)
        step += 1
    return compared


def _numpy_rounds_as_libm() -> bool:
    """Whether numpy's ``arctan2`` gives the C library's results, as the compiled kernels'
    ``atan2`` does. numpy's AVX-512 loops (its ``X86_V4`` dispatch, e.g. on AMD EPYC) differ
    from it by an ulp or so, and so do its ``hypot``, ``arcsin`` and ``arccos``; then the
    reference controller's records agree with the compiled ones to rounding, not bit for bit.
    (Setting ``NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL"`` restores the exact match.)"""
    y, x = np.random.default_rng(0).uniform(-4.0, 4.0, (2, 4096))
    return np.array_equal(np.arctan2(y, x), [math.atan2(a, b) for a, b in zip(y, x, strict=True)])


#: Bit for bit where numpy's transcendental loops are the C library's, else to 1e-14 (m/s, m).
_SAME_ESTIMATE = (
    np.array_equal if _numpy_rounds_as_libm() else (lambda a, b: np.allclose(a, b, rtol=0.0, atol=1e-14))
)


def _assert_same_records(fast, ref) -> None:
    assert set(fast.last_perception) == set(ref.last_perception)
    for name, nb in ref.last_perception.items():
        got = fast.last_perception[name]
        for field in ("distance", "bearing", "x", "y", "indices"):
            assert np.array_equal(getattr(got, field), getattr(nb, field))
        assert np.array_equal(fast.last_errors[name], ref.last_errors[name])
    assert set(fast.last_estimates) == set(ref.last_estimates)
    for name, out in ref.last_estimates.items():
        got = fast.last_estimates[name]
        assert _SAME_ESTIMATE(got.compensation, out.compensation)
        assert np.array_equal(got.estimated, out.estimated) and got.estimated.dtype == out.estimated.dtype
        assert _SAME_ESTIMATE(got.mu_hat, out.mu_hat)


# --------------------------------------------------------------------------- whole episodes

SHORT = {"world": {"max_time": 20.0}}


@needs_numba
@pytest.mark.parametrize(
    ("config", "variant", "sections"),
    [
        # full length
        ("basic_4", "thesis", {}),
        ("addition_lab", "thesis", {}),
        ("extraction", "robust_corrected", {}),
        ("estimator_mismatch", "appendix", {}),
        ("random_churn", "thesis", {}),
        # the first 20 s
        ("basic_4_lab", "robust", SHORT),
        ("extended_7", "thesis_nodeadzone", SHORT),
        ("estimator_mismatch", "appendix_fixed", SHORT),
        ("estimator_mismatch", "corrected", {**SHORT, "lidar": {"noise_std": 0.005, "dropout": 0.02}}),
        (
            "random_churn",
            "robust_appendix",
            {"world": {"max_time": 30.0}, "lidar": {"noise_std": 0.003, "noise_rel": 0.01}},
        ),
        ("configs/bench/straight_behind.yaml", "robust", SHORT),
        ("configs/bench/lookalike_posts.yaml", "robust", SHORT),
        ("configs/bench/lattice_19.yaml", "appendix_persist", {"world": {"max_time": 10.0}}),
    ],
)
def test_compiled_equals_reference_over_whole_episodes(config, variant, sections):
    assert _episode(config, VARIANTS[variant], seed=3, **sections) > 0


@needs_numba
@pytest.mark.parametrize("variant", ["appendix", "robust_corrected"])
def test_lazy_records_equal_the_reference_records(variant):
    _episode("basic_4_lab", VARIANTS[variant], seed=1, check_records=True, world={"max_time": 10.0})


@needs_numba
@pytest.mark.parametrize("threads", [1, 2])
def test_act_batch_on_vector_env_equals_one_reference_per_world(monkeypatch, threads):
    """Churn in 3 worlds (slots change owner, ids looked up as nexus_{id}), lab noise; with 2
    threads the parallel driver runs (its threshold lowered to every call)."""
    monkeypatch.setattr(batched, "PARALLEL_MIN_ROWS", 1)
    launches = []

    def counted(fn, threads, *args):
        launches.append(threads)
        return run_parallel(fn, threads, *args)

    monkeypatch.setattr(batched, "run_parallel", counted)
    env = FormationVectorEnv(
        "random_churn", num_worlds=3, seed=5, world={"max_time": 30.0}, lidar={"noise_std": 0.004}
    )
    obs, info = env.reset()
    one = formation_env.parallel_env("random_churn")
    fast = ThesisController.from_env(one, estimator="corrected", c2=0.5, threads=threads)
    refs = [ReferenceThesisController.from_env(one, estimator="corrected", c2=0.5) for _ in range(3)]
    highest_id = 0
    for step in range(299):  # the episode ends at 30 s: stop before the autoreset
        active, ids = info["active"], info["agent_id"]
        highest_id = max(highest_id, int(ids.max()))
        commands = fast.act_batch(obs, active, ids)
        assert commands.dtype == np.float32 and commands.shape == (*active.shape, 2)
        actions = np.zeros_like(commands)
        for m, ref in enumerate(refs):
            slots = np.flatnonzero(active[m])
            want = ref.act({f"nexus_{ids[m, k]}": obs[m, k] for k in slots})
            for k in slots:
                actions[m, k] = want[f"nexus_{ids[m, k]}"]
            assert not commands[m, ~active[m]].any(), "inactive slots command zero"
        assert np.array_equal(commands, actions), f"step {step}"
        obs, _, _, _, info = env.step(actions)
    assert highest_id > 6, "some robot joined (a new id took a slot)"
    if threads > 1 and parallel_usable() and max_threads() > 1:
        assert launches and set(launches) == {2}, "the parallel driver ran"


# --------------------------------------------------------------------------- random scans


def _mast_scan(rng: np.random.Generator, rays: int) -> np.ndarray:
    """Masts of radius 0.05 m (exact ray-circle hits), some straight behind, with noise,
    dropout, spikes and readings exactly at the range limits."""
    theta = -math.pi + np.arange(rays) * (2.0 * math.pi / rays)
    best = np.full(rays, np.inf)
    for _ in range(rng.integers(0, 7)):
        phi = rng.choice([rng.uniform(-math.pi, math.pi), math.pi - rng.uniform(0, 0.1)])
        dist = rng.uniform(0.2, 1.4)
        cx, cy = dist * math.cos(phi), dist * math.sin(phi)
        b = np.cos(theta) * cx + np.sin(theta) * cy
        disc = b * b - (cx * cx + cy * cy - 0.05**2)
        t = b - np.sqrt(np.where(disc >= 0, disc, 0.0))
        best = np.where((disc >= 0) & (t > 0) & (t < best), t, best)
    scan = np.where(np.isfinite(best), best, 0.0)
    scan = scan + rng.normal(0.0, rng.choice([0.0, 0.003, 0.02]), rays) * (scan > 0)
    scan[rng.random(rays) < rng.choice([0.0, 0.05])] = 0.0
    spikes = rng.random(rays) < rng.choice([0.0, 0.01])
    scan[spikes] = rng.uniform(0.2, 1.3, int(spikes.sum()))
    edges = rng.random(rays) < 0.005
    scan[edges] = rng.choice([0.25, 1.2], int(edges.sum()))
    return np.clip(scan, 0.0, 4.0).astype(np.float32)


@needs_numba
@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**32 - 1),
    variant=st.sampled_from(sorted(VARIANTS)),
    rays=st.sampled_from([360, 120]),
)
def test_compiled_equals_reference_on_random_scan_sequences(seed, variant, rays):
    rng = np.random.default_rng(seed)
    options = dict(VARIANTS[variant])
    kw = {"rays": rays, "control_dt": 0.1, "max_speed": float(rng.choice([0.15, 0.6]))}
    if rays != G:
        options["perception_options"] = {"gap": 3}
    d = {f"nexus_{i}": float(rng.uniform(0.6, 1.0)) for i in range(1, 5)}
    fast = ThesisController(d, **kw, **options)
    ref = ReferenceThesisController(d, **kw, **options)
    for step in range(6):
        names = [n for n in d if rng.random() < 0.8]
        obs = {n: _mast_scan(rng, rays) for n in names}
        _assert_same(fast.act(obs), ref.act(obs), f"step {step}")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_numpy_path_equals_reference_on_scan_sequences(variant):
    # The batched controller's own numpy path (the one NUMBA_DISABLE_JIT leaves) keeps each
    # slot's perception, dead-zone and estimator memory as the reference keeps its per-agent
    # state: equal commands and records step after step, robots coming and going.
    rng = np.random.default_rng(sorted(VARIANTS).index(variant))
    d = {f"nexus_{i}": float(rng.uniform(0.6, 1.0)) for i in range(1, 5)}
    fast = ThesisController(d, control_dt=0.1, max_speed=0.6, backend="numpy", **VARIANTS[variant])
    ref = ReferenceThesisController(d, control_dt=0.1, max_speed=0.6, **VARIANTS[variant])
    for step in range(6):
        names = [n for n in d if rng.random() < 0.8]
        obs = {n: _mast_scan(rng, G) for n in names}
        _assert_same(fast.act(obs), ref.act(obs), f"{variant} step {step}")
        _assert_same_records(fast, ref)


# --------------------------------------------------------------------------- the array API


def _scans(rng, worlds, slots, rays=G):
    return np.stack([[_mast_scan(rng, rays) for _ in range(slots)] for _ in range(worlds)])


BACKENDS = ["numba", "numpy"] if COMPILED else ["numpy"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_act_batch_equals_per_agent_act_with_inactive_slots(backend):
    rng = np.random.default_rng(7)
    d = {f"nexus_{i}": 0.7 + 0.05 * i for i in range(1, 13)}
    fast = ThesisController(d, max_speed=0.6, estimator="appendix", backend=backend)
    refs = [ReferenceThesisController(d, max_speed=0.6, estimator="appendix") for _ in range(3)]
    ids = np.arange(1, 13).reshape(3, 4)
    for step in range(8):
        scans = _scans(rng, 3, 4)
        active = rng.random((3, 4)) < 0.8
        scans[~active] = np.nan  # never read nor validated
        out = fast.act_batch(scans, active, ids)
        for m in range(3):
            want = refs[m].act({f"nexus_{ids[m, k]}": scans[m, k] for k in np.flatnonzero(active[m])})
            for k in range(4):
                expected = want.get(f"nexus_{ids[m, k]}", np.zeros(2, np.float32))
                assert np.array_equal(out[m, k], expected), (step, m, k)


def _left_scan(distance: float) -> np.ndarray:
    scan = np.zeros(G, dtype=np.float32)
    scan[269:272] = distance  # one neighbor at +pi/2
    return scan


@pytest.mark.parametrize("backend", BACKENDS)
def test_slot_changing_owner_starts_fresh(backend):
    # A slot that just sent +0.1 (neighbor at 1.0 m, d 0.8) zeroes its next raw -0.09 (neighbor
    # at 0.62 m: sum -0.09 + 0.1 = 0.01 < v_min); a fresh slot keeps -0.09.
    policy = ThesisController(0.8, backend=backend)
    first = _left_scan(1.0)[None, None]
    close = _left_scan(0.62)[None, None]
    on = np.ones((1, 1), dtype=bool)

    def owner(n):
        return np.array([[n]])

    def primed(n):  # a new owner n: fresh, sends +0.1
        assert policy.act_batch(first, on, owner(n))[0, 0, 1] == pytest.approx(0.1, abs=1e-7)

    primed(1)
    assert policy.act_batch(close, on, owner(1))[0, 0, 1] == 0.0  # same owner: memory cancels
    primed(2)
    assert policy.act_batch(close, on, owner(3))[0, 0, 1] == pytest.approx(-0.09, abs=1e-6)
    primed(4)
    policy.act_batch(first, ~on, owner(4))  # inactive for a call: the slot is forgotten
    assert policy.act_batch(close, on, owner(4))[0, 0, 1] == pytest.approx(-0.09, abs=1e-6)
    primed(5)
    new_episode = policy.act_batch(close, on, owner(5), episode_start=np.array([True]))
    assert new_episode[0, 0, 1] == pytest.approx(-0.09, abs=1e-6)
    primed(6)
    assert policy.act_batch(close, on, owner(6), episode_start=np.array([False]))[0, 0, 1] == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_slot_changing_owner_resets_the_estimator(backend):
    # corrected estimator, e = 0.2 at +pi/2: mu_hat 0.04 then 0.072 (tests/test_policies.py); a
    # new owner starts at 0 again: the compensation of its first step is that of mu_hat 0.04.
    policy = ThesisController(0.8, estimator="corrected", v_min=0.0, backend=backend)
    scans = np.stack([_left_scan(1.0)])[None]
    on = np.ones((1, 1), dtype=bool)
    first = policy.act_batch(scans, on, np.array([[1]]))
    second = policy.act_batch(scans, on, np.array([[1]]))
    assert first[0, 0, 1] == pytest.approx(0.1 - 2.9 * 0.04, abs=1e-6)
    assert second[0, 0, 1] == pytest.approx(0.1 - 2.9 * 0.072, abs=1e-6)
    again = policy.act_batch(scans, on, np.array([[4]]))
    assert np.array_equal(again, first)


def test_desired_distance_per_slot_from_ids_or_explicit():
    policy = ThesisController({"nexus_1": 0.8, "nexus_2": 0.9}, v_min=0.0)
    scans = np.stack([_left_scan(1.0), _left_scan(1.0)])[None]
    on = np.ones((1, 2), dtype=bool)
    out = policy.act_batch(scans, on, np.array([[1, 2]]))
    np.testing.assert_allclose(out[0, :, 1], [0.1, 0.05], atol=1e-7)  # 0.5 (1.0 - d)
    out = policy.act_batch(scans, on, np.array([[1, 2]]), desired=np.array([[0.6, 1.0]]))
    np.testing.assert_allclose(out[0, :, 1], [0.2, 0.0], atol=1e-7)
    with pytest.raises(ValueError, match="agent_id"):
        ThesisController({"nexus_1": 0.8}).act_batch(scans, on)
    assert ThesisController(0.8).act_batch(scans, on)[0, 0, 1] == pytest.approx(0.1, abs=1e-7)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a: {**a, "scans": a["scans"].astype(np.float64)}, "scans: expected dtype float32"),
        (lambda a: {**a, "scans": a["scans"][..., :-1]}, r"scans: expected an array of shape \(M, K, 360\)"),
        (lambda a: {**a, "scans": a["scans"][0]}, "scans: expected"),
        (lambda a: {**a, "active": a["active"][:, :1]}, "active: expected"),
        (lambda a: {**a, "active": a["active"].astype(int)}, "active: expected"),
        (lambda a: {**a, "agent_id": a["agent_id"].astype(float)}, "agent_id: expected"),
        (lambda a: {**a, "desired": np.ones((2, 2))}, "desired: expected shape"),
        (lambda a: {**a, "episode_start": np.ones(3, dtype=bool)}, "episode_start: expected"),
    ],
)
def test_act_batch_rejects_wrong_shapes_and_dtypes(change, message):
    args = {
        "scans": np.zeros((2, 3, G), dtype=np.float32),
        "active": np.ones((2, 3), dtype=bool),
        "agent_id": np.arange(1, 7).reshape(2, 3),
    }
    with pytest.raises(ValueError, match=message):
        ThesisController(0.8).act_batch(**change(args))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_act_batch_names_world_and_slot_of_a_non_finite_scan(bad, backend):
    scans = np.zeros((2, 3, G), dtype=np.float32)
    active = np.ones((2, 3), dtype=bool)
    scans[1, 2, 17] = bad
    policy = ThesisController(0.8, backend=backend)
    with pytest.raises(ValueError, match=r"scans\[1, 2\] \(world 1, slot 2\)"):
        policy.act_batch(scans, active)
    active[1, 2] = False
    assert not policy.act_batch(scans, active).any()  # inactive: not validated
    desired = np.full((2, 3), 0.8)
    desired[0, 1] = np.nan
    with pytest.raises(ValueError, match=r"desired\[0, 1\] \(world 0, slot 1\)"):
        policy.act_batch(scans, active, desired=desired)


def test_dict_act_names_the_agent_of_a_non_finite_scan():
    scan = _left_scan(1.0)
    scan[3] = np.nan
    with pytest.raises(ValueError, match="'nexus_2'"):
        ThesisController(0.8).act({"nexus_1": _left_scan(1.0), "nexus_2": scan})


def test_dict_act_keeps_state_per_id_and_mixed_dtypes_run_the_reference():
    d = {"nexus_1": 0.8, "nexus_2": 0.9, "nexus_3": 0.7}
    fast, ref = ThesisController(d), ReferenceThesisController(d)
    rng = np.random.default_rng(3)
    for step, names in enumerate(
        [["nexus_1", "nexus_2"], ["nexus_2", "nexus_3", "nexus_1"], ["nexus_3"], ["nexus_1", "nexus_3"]]
    ):
        obs = {n: _mast_scan(rng, G) for n in names}
        if step == 3:
            obs["nexus_1"] = obs["nexus_1"].astype(np.float64)  # mixed dtypes
        _assert_same(fast.act(obs), ref.act(obs), f"step {step}")
        assert set(fast.states) == set(ref.states) == set(names)
        for name in names:
            assert fast.states[name].d == ref.states[name].d
            assert np.array_equal(fast.states[name].memory.u_prev, ref.states[name].memory.u_prev)


# --------------------------------------------------------------------------- backends


def _forbid_compiled(monkeypatch) -> None:
    """Make every compiled controller entry point raise, as if numba were unavailable."""

    def unavailable(*_args, **_kwargs):
        raise RuntimeError("compiled controller code ran")

    for name in ("act_rows", "act_rows_parallel", "first_nonfinite", "batch_rows", "batch_commit"):
        monkeypatch.setattr(kernels, name, unavailable)


def test_backend_selection(monkeypatch):
    assert batched.resolve_backend("numpy") == "numpy"
    monkeypatch.setenv("FORMATION_ENV_CONTROLLER", "numpy")
    assert batched.resolve_backend("auto") == "numpy"
    assert ThesisController(0.8).backend == "numpy"
    monkeypatch.delenv("FORMATION_ENV_CONTROLLER")
    assert batched.resolve_backend("auto") == ("numba" if COMPILED else "numpy")
    with pytest.raises(ValueError, match="controller backend"):
        batched.resolve_backend("cuda")
    monkeypatch.setenv("FORMATION_ENV_CONTROLLER", "gpu")
    with pytest.raises(ValueError, match="FORMATION_ENV_CONTROLLER"):
        batched.resolve_backend("auto")


@pytest.mark.parametrize("select", ["argument", "environment", "numba absent"])
def test_numpy_path_runs_nothing_compiled(monkeypatch, select):
    env = formation_env.parallel_env("basic_4_lab", world={"max_time": 5.0})
    if select == "environment":
        monkeypatch.setenv("FORMATION_ENV_CONTROLLER", "numpy")
    if select == "numba absent":
        monkeypatch.setattr(kernels, "COMPILED", False)
    _forbid_compiled(monkeypatch)
    fast, ref = _pair(env, VARIANTS["robust_corrected"], backend="numpy" if select == "argument" else "auto")
    assert fast.backend == "numpy"
    obs, _ = env.reset(seed=2)
    while env.agents:
        actions = ref.act(obs)
        _assert_same(fast.act(obs), actions, "numpy path")
        obs, *_ = env.step(actions)
    scans = np.zeros((1, 2, G), dtype=np.float32)
    scans[0, 1, 5] = np.inf
    with pytest.raises(ValueError, match=r"scans\[0, 1\]"):
        fast.act_batch(scans, np.ones((1, 2), dtype=bool), np.array([[1, 2]]))


def test_runs_without_numba_installed():
    """A fresh interpreter in which ``import numba`` fails: the controller imports, takes the
    numpy path and gives the reference's commands."""
    script = textwrap.dedent(
        """
        import sys
        sys.modules["numba"] = None  # import numba -> ImportError
        import numpy as np
        import formation_env
        from baselines import ReferenceThesisController, ThesisController
        from baselines.thesis import kernels
        assert not kernels.AVAILABLE and not kernels.COMPILED
        env = formation_env.parallel_env("basic_4_lab", world={"max_time": 2.0})
        obs, _ = env.reset(seed=4)
        fast = ThesisController.from_env(env, estimator="corrected")
        ref = ReferenceThesisController.from_env(env, estimator="corrected")
        assert fast.backend == "numpy"
        while env.agents:
            want = ref.act(obs)
            got = fast.act(obs)
            assert all(np.array_equal(got[a], want[a]) for a in want)
            obs, *_ = env.step(want)
        print("ok")
        """
    )
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("ok")
