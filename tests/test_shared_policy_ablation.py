"""benchmarks/shared_policy_ablation.py: the table from episode rows, by hand (no training here)."""

from benchmarks.shared_policy_ablation import (
    ROWS,
    SCENARIO_VALIDATION,
    SCENARIOS,
    START_OVERRIDES,
    START_ROWS,
    VARIANTS,
    markdown,
    summarise,
)


def _row(variant, scenario, seed, success=True, steady=0.02, collisions=0, resettled=3, drift=0.0):
    return {
        "variant": variant,
        "scenario": scenario,
        "seed": seed,
        "success": success,
        "steady_rms_error": steady,
        "collisions": collisions,
        "events": 4,
        "events_resettled": resettled,
        "drift_speed": drift,
    }


def test_every_start_row_names_a_variant_that_trains_its_own_start():
    for name, (_, variant) in START_ROWS.items():
        assert variant is None or variant in START_OVERRIDES, name
    assert set(START_OVERRIDES) <= set(VARIANTS)
    assert ROWS[0] == "thesis" and len(set(ROWS)) == len(ROWS)


def test_the_table_sums_the_churn_episodes_and_names_the_failing_scenarios():
    churn = "train/scenarios/churn_eval.yaml"
    rows = [
        _row("thesis", churn, 1, steady=0.01),
        _row("thesis", churn, 2, steady=0.02),
        _row("no_ranges_start", churn, 1, steady=0.03, collisions=2, resettled=1, drift=0.01),
        _row("no_ranges_start", churn, 2, steady=0.05, resettled=2, drift=0.03),
        _row("no_ranges_start", "thesis/basic_4", 0, success=False, steady=0.04),
    ]
    rows += [
        _row("no_ranges_start", s, seed, success=not (s == SCENARIOS[0] and seed == SCENARIO_VALIDATION[0]))
        for s in SCENARIOS
        for seed in range(*SCENARIO_VALIDATION)
    ]
    table = summarise(rows)
    assert list(table) == ["thesis", "no_ranges_start"]  # the table's order, rows without episodes left out
    start = table["no_ranges_start"]
    assert start["steady_rms_mean"] == 0.04 and start["episodes_with_collisions"] == 1
    assert (start["resettled"], start["events"], start["drift_median"]) == (3, 8, 0.02)
    episodes = len(SCENARIOS) * (SCENARIO_VALIDATION[1] - SCENARIO_VALIDATION[0])
    assert (start["larger_success"], start["larger_episodes"]) == (episodes - 1, episodes)
    line = markdown(table).splitlines()[-1]
    assert line.startswith("| no_ranges_start | no_ranges's DAgger start alone")
    assert "| 0.0400 (2.67x) | 1/2 | 3/8 | 0.020 | fails, 0.0400 m |" in line
    assert f"{episodes - 1}/{episodes} ({SCENARIOS[0].split('/')[1]} 4/5)" in line
