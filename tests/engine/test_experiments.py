"""The paper's experiments on three seeds: the claims the model must meet (issue "the field
decides": Fig. 8 and the validation) asserted from the JSON, the JSON's shape for the others.

Which of the paper's findings the model reproduces is reported, not asserted, here: the verdicts
are in each experiment's `findings` and in report.md. They run the same code as
`bindbot experiment`, with fewer trials where a claim allows it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from engine.experiments.registry import EPUCK_NAMES, NAMES, experiment

ROOT = Path(__file__).resolve().parents[2]
SEEDS = [1, 2, 3]
REDUCED_TRIALS = {"response-time": 1, "grasp-targets": 1, "heading-steps": 4, "tuned-heading": 6, "validation": 20, "obstacle": 30}


CONTROLS_SEED = 1  # the controls run against the model's own runs on this seed
_CONTROLS_SEED_RUNS: dict[str, dict] = {}  # those runs, kept for the controls test (the slowest here)


def model_run(name: str, seed: int) -> dict:
    """An experiment's reduced run for a seed, computed once for the controls' seed."""
    if seed != CONTROLS_SEED:
        return experiment(name).run(trials=REDUCED_TRIALS[name], seed=seed)
    if name not in _CONTROLS_SEED_RUNS:
        _CONTROLS_SEED_RUNS[name] = experiment(name).run(trials=REDUCED_TRIALS[name], seed=seed)
    return _CONTROLS_SEED_RUNS[name]


@pytest.fixture(scope="module", params=SEEDS, ids=[f"seed{s}" for s in SEEDS])
def results(request):
    return {name: model_run(name, request.param) for name in EPUCK_NAMES}


R, N, D = "reproduced", "not reproduced", "descriptive"
# What the model gives, seed for seed (1, 2, 3) on the reduced trials: the verdicts, reported as
# they are (docs/experiments.md); a change in the model that moves one must show here.
EXPECTED = {
    "response-time.visual-grows": N,
    "response-time.proprio-grows": R,
    "response-time.visual-more": R,
    "heading-steps.5-15-25.proprio-disturbs-less": R,
    "heading-steps.5-15-25.no-delay-settles": D,
    "heading-steps.15-30-50.proprio-disturbs-less": R,
    "heading-steps.15-30-50.no-delay-settles": D,
    "grasp-targets.proximal-proprio-longer": N,
    "grasp-targets.middle-reported": D,
    "grasp-targets.distal-reported": D,
    "tuned-heading.ends-at-commands": D,
    "tuned-heading.visual-lags": N,
    "tuned-heading.proprio-lags": R,
    "tuned-heading.visual-lags-more": N,
    "validation.finds-in-every-direction": R,
    "validation.similar-reliability": R,
    "validation.trials-to-find": D,
    "obstacle.no-delay-avoids": R,
    "obstacle.proprio-collides": R,
    "obstacle.collisions-rise": R,
    "obstacle.visual-still-avoids": R,
    "obstacle.proprio-worse-than-visual": R,
    "obstacle.visual-sets-off-elsewhere": R,
    "obstacle.visual-reaches-later": N,
}


def test_every_verdict_is_the_models(results):
    found = {f.id: f for name in EPUCK_NAMES for f in experiment(name).findings(results[name])}
    assert set(found) == set(EXPECTED)
    wrong = {fid: f.verdict for fid, f in found.items() if f.verdict != EXPECTED[fid]}
    assert not wrong, wrong
    for f in found.values():
        assert f.paper_quote and f.check and (f.verdict == D or f.statistic is not None)
        if f.deterministic:
            assert f.experiment in ("response-time", "grasp-targets")


def test_the_controls_make_every_delay_and_asymmetry_finding_fail():
    """Label-swap and no-delay on reduced trials: each finding the model reproduces that claims
    an asymmetry between the cues (or an effect of a delay) is not reproduced under the control;
    an asymmetry the model does not reproduce turns round under the swap."""
    from engine.experiments.trials import CONTROLS

    models = {}  # each experiment's own findings, once
    for control, variant in CONTROLS.items():
        for name in EPUCK_NAMES:
            module = experiment(name)
            if name not in models:
                models[name] = {f.id: f for f in module.findings(model_run(name, CONTROLS_SEED))}
            model = models[name]
            controlled = {f.id: f.verdict for f in module.findings(module.run(trials=REDUCED_TRIALS[name], seed=CONTROLS_SEED, variant=variant))}
            for fid, f in model.items():
                if control not in f.applicable_controls():
                    continue
                if EXPECTED[fid] == R:
                    assert controlled[fid] == N, (control, fid)
                elif control == "label-swap":
                    assert controlled[fid] == R or fid == "grasp-targets.proximal-proprio-longer", (control, fid, controlled[fid])


def test_fig8_no_delay_avoids_and_reaches(results):
    none = results["obstacle"]["conditions"]["none"]
    assert none["trials"] == 30 and none["success_rate"] >= 0.9


def test_fig8_collisions_rise_with_the_proprioceptive_delay(results):
    curve = results["obstacle"]["proprio_delay_curve"]
    assert curve["delay_s"] == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2])
    assert len(curve["collision_rate"]) == len(curve["reach_rate"]) == 7
    assert curve["collision_rate"][0] <= 0.1
    assert max(curve["collision_rate"]) >= 0.7  # by 1.2 s or earlier


def test_fig8_no_deadlock(results):
    curve = results["obstacle"]["proprio_delay_curve"]
    for delay, stuck in zip(curve["delay_s"], curve["timeouts_without_collision"]):
        if delay <= 0.4:
            assert stuck <= 3, f"{stuck} of 30 trials stuck without a collision at {delay} s"


def test_fig8_visual_delay_sets_off_elsewhere_and_still_avoids(results):
    c = results["obstacle"]["conditions"]
    assert c["visual"]["collision_rate"] <= 0.1
    assert c["visual"]["reach_rate"] >= 0.9
    assert c["visual"]["initial_heading_error_deg"] > c["none"]["initial_heading_error_deg"] + 5.0


def test_validation_finds_and_avoids_in_every_direction(results):
    data = results["validation"]
    assert data["targets_deg"] == [30, 60, 135, 165] and data["trials"] == 20
    for r in data["results"]:
        assert r["success_rate"] >= 0.9, r["target_deg"]


def test_response_time_json(results):
    data = results["response-time"]
    assert data["delays_s"] == pytest.approx([0.1 * i for i in range(13)])
    assert len(data["visual"]) == len(data["proprio"]) == 13
    assert data["visual"][0] == data["proprio"][0]  # no delay is the same condition
    assert data["start_heading_deg"] == 0.0 and data["target"]["bearing_deg"] == 60.0


def test_grasp_targets_json(results):
    data = results["grasp-targets"]
    assert data["delays_s"] == [0.5, 0.7, 1.0, 1.2]
    targets = data["targets"]
    assert len(targets) == 3
    distances = [t["distance_m"] for t in targets]
    assert distances == sorted(distances)  # the first the most proximal
    for t in targets:
        assert set(t) >= {"name", "distance_m", "bearing_deg", "no_delay", "visual", "proprio"}
        assert len(t["visual"]) == len(t["proprio"]) == 4


def test_heading_steps_json(results):
    data = results["heading-steps"]
    assert [s["headings_deg"] for s in data["sequences"]] == [[5, 15, 25], [15, 30, 50]]
    for sequence in data["sequences"]:
        assert sequence["delay_s"] > 0
        for c in ("none", "visual", "proprio"):
            condition = sequence["conditions"][c]
            assert len(condition["final_heading_deg"]) == 3
            assert condition["heading_error_deg_s"] > 0


def test_tuned_heading_json(results):
    data = results["tuned-heading"]
    assert data["headings_deg"] == [0, 15, 30, 50] and data["delay_steps"] == 15
    for c in ("none", "visual", "proprio"):
        assert len(data["conditions"][c]["final_heading_deg"]) == 4
        assert len(data["conditions"][c]["reach_time_s"]) == 4


def test_obstacle_json(results):
    data = results["obstacle"]
    for c in ("none", "visual", "proprio"):
        assert set(data["conditions"][c]) >= {"reach_rate", "collision_rate", "mean_path_m", "mean_time_s", "initial_heading_error_deg",
                                               "mean_time_near_obstacle_s", "mean_speed_near_obstacle_m_s"}
        for run in data["conditions"][c]["runs"]:
            # every path on this layout passes the block within IR range, and no faster than top speed
            assert 0 < run["time_near_obstacle_s"] <= (run["time_s"] or data["time_limit_s"])
            assert 0 < run["speed_near_obstacle_m_s"] <= 0.128


def test_noisy_trials_differ_between_seeds_and_repeat_within_one():
    a = experiment("obstacle").run(trials=3, seed=5)
    b = experiment("obstacle").run(trials=3, seed=5)
    c = experiment("obstacle").run(trials=3, seed=6)
    paths = lambda data: [run["path"] for run in data["conditions"]["none"]["runs"]]  # noqa: E731
    assert paths(a) == paths(b)
    assert paths(a) != paths(c)
    assert len({json.dumps(p) for p in paths(a)}) == 3  # trials differ from one another


def test_parallel_and_serial_trials_agree():
    from engine.experiments import obstacle
    from engine.experiments.trials import run_trials, trial_seeds

    jobs = [("proprio", 1.0, s) for s in trial_seeds(9, 4)]
    assert run_trials(obstacle._trial, jobs, workers=1) == run_trials(obstacle._trial, jobs, workers=2)


def bindbot(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, env=env, timeout=600)


def test_cli_all_writes_data_figures_report_md_and_report_json(tmp_path):
    result = bindbot("experiment", "all", "--out", str(tmp_path), "--trials", "2", "--seed", "4")
    assert result.returncode == 0, result.stderr
    every = []
    for name in NAMES:
        data = json.loads((tmp_path / f"{name}.json").read_text())
        assert data["findings"]
        every += data["findings"]
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    report = json.loads((tmp_path / "report.json").read_text())
    rows = {row["id"]: row for row in report["findings"]}
    assert list(rows) == [f["id"] for f in every]
    for f in every:  # report.json states what each experiment's JSON holds, and its controls
        row = rows[f["id"]]
        assert set(row) >= {"id", "experiment", "claim", "paper_quote", "verdict", "deterministic", "statistic", "controls"}
        assert row["verdict"] == f["verdict"] in ("reproduced", "not reproduced", "descriptive")
        assert row["reproduced"] == {"reproduced": True, "not reproduced": False, "descriptive": None}[row["verdict"]]
        applicable = {"delay": "no-delay", "asymmetry": "label-swap"}
        assert set(row["controls"]) == {applicable[k] for k in f["kinds"]}  # only the controls that apply
        assert all(v in ("reproduced", "not reproduced") for v in row["controls"].values())
    md = (tmp_path / "report.md").read_text()
    assert "## Controls" in md and "## Stability" in md and "## Robustness" in md
    for name in NAMES:
        assert f"]({name}.png)" in md  # every figure linked
    obstacle = json.loads((tmp_path / "obstacle.json").read_text())
    assert set(obstacle["proprio_delay_curve"]) >= {"delay_s", "collision_rate", "reach_rate"}
    assert set(obstacle["conditions"]["none"]) >= {"reach_rate", "collision_rate"}
    response = json.loads((tmp_path / "response-time.json").read_text())
    assert set(response) >= {"delays_s", "visual", "proprio"}
    assert (tmp_path / "controls" / "obstacle.label-swap.json").exists()


@pytest.mark.parametrize(
    "args, named",
    [
        (["experiment", "nonsense", "--out", "x"], "NAME"),
        (["experiment", "obstacle", "--out", "x", "--trials", "0"], "--trials"),
        (["experiment", "obstacle", "--out", "x", "--seed", "-1"], "--seed"),
    ],
)
def test_cli_bad_arguments(tmp_path, args, named):
    result = bindbot(*[a if a != "x" else str(tmp_path / "x") for a in args])
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert named in result.stderr or "invalid choice" in result.stderr
    assert not (tmp_path / "x").exists()


def test_ablations_break_what_they_remove():
    """The controls of the model claims: take away the free space, let it bypass the delay line,
    remove the boost or the exploration, and the behaviour each is responsible for goes."""
    from engine.experiments import ablation

    data = ablation.run(trials=10, seed=11)
    failed = [f"{f.claim}: {f.measured}" for f in ablation.findings(data) if not f.reproduced]
    assert not failed, failed


def test_wilson_bounds_lie_in_0_1_exactly_at_the_ends():
    """Review r6 #15: 0 of 3 gave a lower bound of 5.55e-17 (printed as such in report.md), n of
    n an upper bound of 0.9999999999999999: floating error, the exact bounds are 0 and 1."""
    from engine.experiments.findings import Statistic
    from engine.stats import rate_difference, wilson

    for n in range(1, 200):
        low, high = wilson(0, n)
        assert low == 0.0 and 0.0 < high <= 1.0, n
        low, high = wilson(n, n)
        assert high == 1.0 and 0.0 <= low < 1.0, n
        for k in range(n + 1):
            low, high = wilson(k, n)
            assert 0.0 <= low <= k / n <= high <= 1.0, (k, n)
    assert Statistic("collision rate (Wilson)", 0.0, *wilson(0, 3), n=3).text().startswith("collision rate (Wilson) = 0, 95 % CI [0, ")
    d, low, high = rate_difference(3, 3, 0, 3)
    assert -1.0 <= low <= d <= high <= 1.0
