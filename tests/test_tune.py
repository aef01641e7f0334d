"""The GA of sec. 5.2.6: operators, batched fitness, checkpoint and resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fmon import mission
from fmon.core import placement
from fmon.core.fire_map import FireMaps
from fmon.sim import ga, tune
from tests.conftest import fmon_child, run_fmon


def test_elites_survive_and_genes_stay_in_bounds() -> None:
    rng = np.random.default_rng(0)
    pop = ga.random_population(rng, 50)
    fitness = rng.random(50)
    new = ga.next_generation(pop, fitness, rng)
    assert new.shape == pop.shape
    top = pop[np.argsort(-fitness)[:5]]  # 10% elitism
    assert np.array_equal(new[:5], top)
    assert (new > ga.LOW).all()
    assert (new < ga.HIGH).all()


def test_children_take_genes_from_the_fittest_half() -> None:
    rng = np.random.default_rng(1)
    pop = np.repeat(np.arange(10.0)[:, None] + 1.0, len(ga.GENES), axis=1)  # row i = i + 1
    fitness = np.arange(10.0)  # rows 5..9 are the fittest half
    new = ga.next_generation(pop, fitness, rng, p_mutation=0.0)
    children = new[1:]
    assert set(np.unique(children).tolist()) <= {6.0, 7.0, 8.0, 9.0, 10.0}
    # uniform crossover mixes parents within a chromosome
    assert any(len(set(row.tolist())) > 1 for row in children)


def test_mutation_rate_and_step() -> None:
    rng = np.random.default_rng(2)
    pop = np.full((2001, len(ga.GENES)), 10.0)
    new = ga.next_generation(pop, np.zeros(2001), rng)[201:]
    changed = new != 10.0
    assert changed.mean() == pytest.approx(0.1, abs=0.01)
    assert np.abs(new - 10.0).max() < 1.0


def test_batched_placement_equals_one_chromosome_at_a_time() -> None:
    m = mission.load("exp1")
    g = m.grid
    maps = FireMaps(g, m.brain_radii, g.disc(20 * g.cell_m))
    rng = np.random.default_rng(3)
    pop = ga.random_population(rng, 4)
    q0 = rng.uniform(1500, 3500, (3, 2))
    centre = np.array(maps.centre_m())
    batch = np.broadcast_to(q0, (4, 3, 2)).copy()
    linked = np.ones((3, 3), dtype=bool)
    rules = placement.PlacementRules(430.0, 25.0, 1.0)
    for _ in range(5):
        batch, _, _ = placement.place(batch, np.broadcast_to(centre, batch.shape),
                                      maps.within_va_reach(batch), linked, pop, rules,
                                      maps)  # fmt: skip
    for i in range(4):
        q = q0.copy()
        ki = placement.FormationConstants(*pop[i])
        for _ in range(5):
            q, _, _ = placement.place(q, np.broadcast_to(centre, q.shape), maps.within_va_reach(q),
                                      linked, ki, rules, maps)  # fmt: skip
        assert batch[i] == pytest.approx(q)


def test_scenarios_are_deterministic_and_held_out_ones_differ() -> None:
    train = tune.scenario_plan(3, 4)
    held = tune.scenario_plan(3, 4, held_out=True)
    assert not set(train) & set(held)
    assert [k for _, k in train] == ["small", "large", "small", "large"]
    a = tune.make_scenario(*train[0])
    tune.make_scenario.cache_clear()
    b = tune.make_scenario(*train[0])
    assert np.array_equal(a.fire, b.fire)
    assert a.growth.keys() == b.growth.keys()
    assert np.array_equal(a.start, b.start)


def test_fitness_prefers_sensible_constants() -> None:
    f = mission.load("exp1").formation
    hand = np.array([[f.c1, f.c2, f.c3, f.c4, f.c5, f.e3, f.t1, f.t2]])
    frozen = np.array([[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 19.0, 19.0]])  # t1 ignores every force
    plan = tune.scenario_plan(0, 2)
    fit = tune.evaluate(np.concatenate([hand, frozen]), plan, None)
    assert fit[0] > fit[1] + 0.2


def _run(tmp: Path, generations: int, resume: Path | None = None) -> dict:
    args = ["tune", "--population", "6", "--generations", str(generations), "--scenarios", "2",
            "--held-out", "0", "--workers", "1", "--seed", "5", "--out", str(tmp / "c.toml"),
            "--json"]  # fmt: skip
    if resume:
        args += ["--resume", str(resume)]
    result = run_fmon(args, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_resume_reaches_the_same_result_as_an_uninterrupted_run(tmp_path: Path) -> None:
    straight = _run(tmp_path / "a", 4)
    # an interrupted run: stop after 2 generations, then resume from its checkpoint to 4
    part = _run(tmp_path / "b", 2)
    ckpt = Path(part["checkpoint"])
    body = json.loads(ckpt.read_text())
    body["generations"] = 4
    ckpt.write_text(json.dumps(body))
    resumed = _run(tmp_path / "b", 4, resume=ckpt)
    assert resumed["constants"] == straight["constants"]
    assert resumed["training_fitness"] == straight["training_fitness"]
    history = [h["best"] for h in json.loads(ckpt.read_text())["history"]]
    straight_history = json.loads(Path(straight["checkpoint"]).read_text())["history"]
    assert history == [h["best"] for h in straight_history]
    assert (tmp_path / "b" / "c.toml").read_text().startswith("# fmon tune")


def test_a_bad_checkpoint_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    result = run_fmon(["tune", "--resume", str(bad), "--out", str(tmp_path / "c.toml")])
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "not a usable tuning checkpoint" in result.stderr


def test_ctrl_c_leaves_a_checkpoint_that_resumes_to_the_same_result(tmp_path: Path) -> None:
    import signal
    import time

    args = ["tune", "--population", "6", "--generations", "30", "--scenarios", "2",
            "--held-out", "0", "--workers", "1", "--seed", "7", "--json"]  # fmt: skip
    out_a, out_b = tmp_path / "a" / "c.toml", tmp_path / "b" / "c.toml"
    ckpt = out_b.with_suffix(".ckpt.json")
    with fmon_child(*args, "--out", str(out_b)) as proc:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if ckpt.exists() and json.loads(ckpt.read_text() or "{}").get("generation", 0) >= 2:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err
    stopped_at = json.loads(ckpt.read_text())["generation"]
    assert 2 <= stopped_at < 29
    resumed = run_fmon([*args, "--out", str(out_b), "--resume", str(ckpt)], timeout=300)
    straight = run_fmon([*args, "--out", str(out_a)], timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout)["constants"] == json.loads(straight.stdout)["constants"]
