"""The polish (learn.polish, learn.polish_run): the ES core against closed forms and the torch
actor, the flips flown while armed against the full episodes, and a polished training run that
resumes to what an uncut one keeps."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.flip.baseline import BaselineController
from tetherperch.flip.evaluate import EpisodeBatch, run_episodes
from tetherperch.flip.strikes import ArmedFlights, count_propeller_strikes, fly_while_armed
from tetherperch.learn import polish as es

torch = pytest.importorskip("torch")

SHAPES = {
    "latent_pi.0.weight": (8, 5),
    "latent_pi.0.bias": (8,),
    "latent_pi.2.weight": (8, 8),
    "latent_pi.2.bias": (8,),
    "mu.weight": (1, 8),
    "mu.bias": (1,),
}
SIZE = sum(int(np.prod(s)) for s in SHAPES.values())


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def _thetas(m: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 0.5, (m, SIZE))


def test_flatten_and_unflatten_are_inverse_in_float32() -> None:
    tensors = es.unflatten(_thetas(1)[0], SHAPES)
    assert all(v.dtype == np.float32 and v.shape == SHAPES[k] for k, v in tensors.items())
    again = es.unflatten(es.flatten(tensors), SHAPES)
    assert all(np.array_equal(again[k], tensors[k]) for k in SHAPES)
    with pytest.raises(ValueError, match="parameter vector"):
        es.unflatten(np.zeros(SIZE + 1), SHAPES)


def test_population_acts_as_the_torch_actor_of_each_member() -> None:
    """Member m's rows get SafeActor's deterministic action of member m's weights."""
    from tetherperch.learn.weights import SafeActor

    thetas = _thetas(3)
    per = 7
    obs = np.random.default_rng(1).normal(0.0, 1.0, (3 * per, 5))
    pop = es.Population(thetas, SHAPES, per)
    got = pop(obs)
    assert got.shape == (3 * per, 1)
    meta = type("Meta", (), {"hidden_units": (8, 8), "obs_names": tuple("abcde")})()
    for m in range(3):
        tensors = {k: torch.from_numpy(v) for k, v in es.unflatten(thetas[m], SHAPES).items()}
        want = SafeActor(tensors, meta)(
            torch.as_tensor(obs[m * per : (m + 1) * per], dtype=torch.float32)
        )
        np.testing.assert_allclose(got[m * per : (m + 1) * per], want.numpy(), atol=1e-5)


def test_a_generation_split_over_cores_flies_each_member_as_whole(sc, monkeypatch) -> None:
    """fly_generation splits the members over jit.cores() threads: every flip's numbers are
    the same bits on one, two or three (an uneven split of five members)."""
    from dataclasses import fields

    from tetherperch import jit

    thetas, wide = _thetas(5, seed=2), es.widened(sc, 1.25)
    flown = {}
    for n in (1, 2, 3):
        monkeypatch.setattr(jit, "cores", lambda n=n: n)
        flown[n] = es.fly_generation(sc, wide, thetas, SHAPES, 3, 4, 8, 1.0)
    for n in (2, 3):
        for f in fields(EpisodeBatch):
            a, b = getattr(flown[1].nominal, f.name), getattr(flown[n].nominal, f.name)
            assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), f.name
        assert np.array_equal(flown[1].randomised.failure, flown[n].randomised.failure)
        assert np.array_equal(flown[1].randomised.disarmed, flown[n].randomised.disarmed)
        assert flown[1].randomised.control_steps == flown[n].randomised.control_steps
    assert flown[1].nominal.success.shape == (20,) and flown[1].randomised.failure.shape == (40,)


def test_live_actions_are_the_actions_on_live_rows_and_zero_on_the_rest() -> None:
    pop = es.Population(_thetas(4), SHAPES, 5)
    obs = np.random.default_rng(2).normal(0.0, 1.0, (20, 5))
    live = np.zeros(20, dtype=bool)
    live[[1, 12, 13]] = True  # members 0 and 2
    got = pop.live_actions(obs, live)
    full = pop(obs)
    assert np.array_equal(got[0:5], full[0:5]) and np.array_equal(got[10:15], full[10:15])
    assert not got[5:10].any() and not got[15:20].any()
    assert not pop.live_actions(obs, np.zeros(20, dtype=bool)).any()


def test_es_gradient_points_up_a_linear_fitness() -> None:
    """Ranked antithetic ES on f = c . theta: the estimate's direction is c's."""
    rng = np.random.default_rng(3)
    c = rng.normal(size=6)
    eps = rng.normal(size=(400, 6))
    theta = np.zeros(6)
    members = np.concatenate([theta + 0.1 * eps, theta - 0.1 * eps])
    g = es.es_gradient(members @ c, eps, 0.1)
    assert g @ c / (np.linalg.norm(g) * np.linalg.norm(c)) > 0.95
    assert np.array_equal(es.es_gradient(-(members @ c), eps, 0.1), -g)


def test_adam_first_step_is_the_learning_rate_along_each_sign() -> None:
    """Bias-corrected Adam's first step is lr * g / (|g| + eps) per coordinate."""
    grad = np.array([3.0, -0.2, 1e-3])
    theta, state = es.adam_step(np.zeros(3), grad, es.AdamState.zeros(3), 0.01)
    np.testing.assert_allclose(theta, 0.01 * grad / (np.abs(grad) + 1e-8), rtol=1e-9)
    assert state.t == 1
    theta2, state2 = es.adam_step(theta, grad, state, 0.01)  # the same gradient: the same step
    np.testing.assert_allclose(theta2 - theta, theta, rtol=1e-9)
    assert state2.t == 2


def _batch(ret, success, failure, energy) -> EpisodeBatch:
    n = len(ret)
    z = np.zeros(n)
    return EpisodeBatch(
        success=np.asarray(success, dtype=bool),
        failure=np.asarray(failure, dtype=np.int8),
        episode_return=np.asarray(ret, dtype=float),
        return_r1=z,
        return_r2=z,
        disarm_time_s=z,
        energy_j=np.asarray(energy, dtype=float),
        peak_tension_n=z,
        length_s=z,
    )


def test_fitness_is_the_capped_return_less_its_penalties() -> None:
    """Two members of two nominal and two randomised flips each, against a baseline of
    return 100 and energy 10 J: each term of the module docstring's sum, by hand."""
    p = es.PROPELLER
    nominal = _batch([110, 130, 200, 200], [1, 1, 1, 0], [0, 0, 0, p], [8, 8, 9, 11])
    randomised = ArmedFlights(
        disarmed=np.array([True, False, True, True]),
        failure=np.array([0, 0, 0, 0], dtype=np.int8),
        control_steps=10,
    )
    fit = es.fitness(es.Generation(nominal, randomised, 2), 100.0, 10.0)
    want0 = 1.2 - es.FAILURE_WEIGHT * 0.5  # one randomised flip still armed at the limit
    want1 = (
        es.RETURN_CAP  # 2.0 capped
        - es.FAILURE_WEIGHT * 0.5  # one nominal failure
        - es.STRIKE_WEIGHT * 0.5  # and it was a strike
        - es.ENERGY_WEIGHT * (1.0 - es.ENERGY_KNEE)
    )
    np.testing.assert_allclose(fit, [want0, want1], rtol=1e-12)


def test_the_armed_limit_is_three_baseline_disarms_of_the_kit_at_most_the_episode(sc) -> None:
    assert es.armed_limit_s(sc, 1.34) == pytest.approx(4.02)  # the paper's kit
    slow = replace(sc, flip=replace(sc.flip, t_max_s=6.0))
    assert es.armed_limit_s(slow, 2.5) == 6.0  # a slower kit: the episode bounds it
    assert es.armed_limit_s(sc, math.nan) == sc.flip.t_max_s  # a baseline that never disarms


def test_widened_ranges_keep_their_bounds(sc) -> None:
    assert es.widened(sc, 1.0).learn == sc.learn
    lc, w = sc.learn, es.widened(sc, 1.25).learn
    assert w.thrust_spread == pytest.approx(lc.thrust_spread * 1.25)
    assert w.free_length_spread == pytest.approx(lc.free_length_spread * 1.25)
    assert w.attitude_lag_min_s == lc.attitude_lag_min_s
    span = lc.attitude_lag_max_s - lc.attitude_lag_min_s
    assert w.attitude_lag_max_s == pytest.approx(lc.attitude_lag_min_s + 1.25 * span)
    wide = es.widened(sc.with_values(learn={"thrust_spread": 0.9}), 3.0).learn
    assert wide.thrust_spread == 0.95  # a spread stays below 1


def test_flights_while_armed_agree_with_whole_episodes(sc) -> None:
    """Under randomisation the baseline often hovers: each flip flown while armed ends as the
    whole episode says (disarmed where it succeeded, the same failure where it failed
    armed), and the live-rows path flies the same bits."""
    keys = np.arange(40)
    base = BaselineController.from_scenario(sc)
    whole = run_episodes(sc, base, keys, record=None, randomize=True)
    armed = fly_while_armed(sc, base, keys, randomize=True)
    assert np.array_equal(armed.disarmed[whole.success], np.ones(whole.success.sum(), bool))
    never = np.isnan(whole.disarm_time_s)
    assert np.array_equal(armed.failure[never], whole.failure[never])
    assert np.array_equal(armed.disarmed, ~np.isnan(whole.disarm_time_s) & (armed.failure == 0))
    assert 0 < whole.success.sum() < len(keys)  # both kinds of ending are covered

    class Live:
        def __init__(self) -> None:
            self.rows: list[int] = []

        def reset(self, n):
            base.reset(n)

        def __call__(self, obs):
            return base(obs)

        def live_actions(self, obs, live):
            self.rows.append(int(live.sum()))
            return np.where(live[:, None], base(obs), 0.0)

    live = Live()
    again = fly_while_armed(sc, live, keys, randomize=True)
    assert np.array_equal(again.disarmed, armed.disarmed)
    assert np.array_equal(again.failure, armed.failure)
    assert live.rows[0] == len(keys) and live.rows[-1] < len(keys)  # the live rows shrink
    capped = fly_while_armed(sc, base, keys, randomize=True, max_steps=10)
    assert capped.control_steps == 10 and not capped.disarmed.any()
    strikes = count_propeller_strikes(sc, base, 40, 0)
    assert strikes.strikes == int(np.sum(armed.failure == es.PROPELLER))


# --------------------------------------------------------------------- the polish in a run

POLISH = [
    "learn.polish_generations=4",
    "learn.polish_pairs=2",
    "learn.polish_nominal_episodes=2",
    "learn.polish_randomised_episodes=3",
    "learn.polish_eval_every=1",
    "learn.confirm_episodes=0",
]


def _strike_free(monkeypatch) -> None:
    from test_learn_train import _strike_free as clean

    clean(monkeypatch)


def _sets(extra=()) -> list[str]:
    from test_learn_train import TINY

    return [*TINY, *POLISH, *extra]


def _history(out):
    return json.loads((out / "training.json").read_text())["history"]


def _numbers(history) -> str:
    """The records but their wall times, as JSON text (NaN, no disarm, equals NaN)."""
    return json.dumps([{k: v for k, v in h.items() if k != "wall_s"} for h in history])


@pytest.fixture(scope="module")
def polished(tmp_path_factory):
    """One tiny run (800 steps, 4 generations) by `tetherperch train --json`, its strikes not
    counted (the tiny model strikes in every evaluation, and a model that struck is never
    kept): the out folder and the command's JSON. Tests that change it work on a copy."""
    from conftest import run_cli_in_process

    out = tmp_path_factory.mktemp("polished") / "run"
    with pytest.MonkeyPatch.context() as mp:
        _strike_free(mp)
        args = [x for kv in _sets() for x in ("--set", kv)]
        r = run_cli_in_process(
            "train", "--out", str(out), "--timesteps", "800", "--seed", "3", "--json", *args
        )
    assert r.code == 0, r.stderr
    return out, r.json()


def test_a_run_polishes_when_sac_met_not_all_five(polished, tmp_path) -> None:
    """The tiny run meets nothing: it polishes every generation, each evaluated at SAC's last
    step, kept by the same rule; the finished polish is in the checkpoint; the command
    reports it; Fig. 6 gets the polish's panel."""
    import matplotlib.image

    from tetherperch.learn.checkpoint import find_checkpoint
    from tetherperch.learn.policy import BEST_POLICY, load_actor
    from tetherperch.learn.polish_run import SAC_POLICY
    from tetherperch.report.learn_figures import TrainingHistory, plot_relative_reward

    out, info = polished
    history = _history(out)
    assert [h.get("polish_generation", 0) for h in history] == [0, 0, 1, 2, 3, 4]
    assert [h["timesteps"] for h in history] == [400, 800, 800, 800, 800, 800]
    assert info["polish_generations"] == 4 and info["polish_s"] > 0
    assert (out / SAC_POLICY).is_file() and (out / BEST_POLICY).is_file()
    assert _numbers(find_checkpoint(out)[1]["history"]) == _numbers(history)
    # each generation raised the tiny run's return: the last centre is the kept model
    scores = [h["score"] for h in history]
    assert scores[2:] == sorted(scores[2:]) and max(scores) == scores[-1] > scores[1]
    assert info["best"]["polish_generation"] == 4
    load_actor(out / BEST_POLICY)  # a valid policy file, not SAC's
    assert (out / BEST_POLICY).read_bytes() != (out / SAC_POLICY).read_bytes()
    # Fig. 6: 9.0 in wide at 120 dpi with the polish's panel, 6.4 in without
    res = TrainingHistory.from_json(json.loads((out / "training.json").read_text()))
    fig6 = plot_relative_reward(res, tmp_path / "fig6.png")
    assert matplotlib.image.imread(fig6).shape[1] == 1080
    sac_only = replace(res, history=[h for h in res.history if not h.get("polish_generation")])
    sac_fig = plot_relative_reward(sac_only, tmp_path / "f.png")
    assert matplotlib.image.imread(sac_fig).shape[1] == 768


def test_a_polish_cut_short_resumes_to_what_an_uncut_run_keeps(
    polished, tmp_path, monkeypatch
) -> None:
    """Ctrl-C in the polish's third generation saves SAC's checkpoint without the cut
    polish's records; --resume flies the polish again from the same start and keeps the
    uncut run's file and records."""
    from tetherperch.learn import polish as polish_mod
    from tetherperch.learn.checkpoint import find_checkpoint
    from tetherperch.learn.policy import BEST_POLICY
    from tetherperch.learn.train import train

    _strike_free(monkeypatch)
    sc = load_scenario("paper", sets=_sets())
    real = polish_mod.fly_generation

    def cut(*args, **kwargs):
        if args[4] == 3:  # the generation
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(polish_mod, "fly_generation", cut)
    b = tmp_path / "b"
    first = train(sc, b, timesteps=800, seed=3, progress=False, tensorboard=False)
    assert first.interrupted and first.polish_generations == 3
    cut_state = find_checkpoint(b)[1]
    assert [h.get("polish_generation", 0) for h in cut_state["history"]] == [0, 0]
    assert [h.get("polish_generation", 0) for h in _history(b)] == [0, 0, 1, 2]
    monkeypatch.setattr(polish_mod, "fly_generation", real)
    again = train(sc, b, resume=True, progress=False, tensorboard=False)
    assert not again.interrupted and again.polish_generations == 4
    assert _numbers(again.history) == _numbers(_history(polished[0]))
    assert (b / BEST_POLICY).read_bytes() == (polished[0] / BEST_POLICY).read_bytes()


def test_a_finished_polish_is_not_flown_again_and_more_sac_steps_void_it(
    polished, tmp_path, monkeypatch, cli
) -> None:
    """--resume of a polished run keeps its polish (none flown again, the table says so);
    --resume with more steps trains SAC on, drops the old polish's records and polishes the
    new SAC phase's kept model."""
    import shutil

    from tetherperch.learn.policy import BEST_POLICY
    from tetherperch.learn.polish_run import SAC_POLICY
    from tetherperch.learn.train import train

    _strike_free(monkeypatch)
    out = tmp_path / "run"
    shutil.copytree(polished[0], out)
    kept, start = (out / BEST_POLICY).read_bytes(), (out / SAC_POLICY).read_bytes()
    table = cli("train", "--resume", str(out), "--no-progress")
    assert table.code == 0, table.stderr
    assert "4 generations (an earlier session)" in table.stdout
    assert "polish generation 4" in table.stdout
    assert _numbers(_history(out)) == _numbers(_history(polished[0]))
    assert (out / BEST_POLICY).read_bytes() == kept
    sc = load_scenario("paper", sets=_sets())
    more = train(sc, out, timesteps=1200, resume=True, progress=False, tensorboard=False)
    gens = [h.get("polish_generation", 0) for h in more.history]
    assert [h["timesteps"] for h in more.history][:3] == [400, 800, 1200]
    assert gens == [0, 0, 0, 1, 2, 3, 4] and more.polish_generations == 4
    assert all(h["timesteps"] == 1200 for h in more.history[3:])
    # the new polish started from the new SAC phase's kept model: the 800-step one again
    # unless the 1200-step model scored higher
    sac_kept = max(more.history[:3], key=lambda h: h["score"])
    assert ((out / SAC_POLICY).read_bytes() == start) == (sac_kept["timesteps"] <= 800)


def test_no_polish_when_off_when_sac_met_all_five_or_kept_none(tmp_path, monkeypatch) -> None:
    from tetherperch.learn import polish_run
    from tetherperch.learn.callbacks import EvalRecord, Evaluation

    ev = Evaluation(1.0, 1.0, 1.0, 0.1, 1.0, 80.0, 1.1, 0, 2.0, 1.0, 0)

    def run_with(scores, generations=80, strikes=0):
        e = replace(ev, propeller_strikes=strikes)
        history = [EvalRecord.of(5000 * (i + 1), 1.0, e, s, 64) for i, s in enumerate(scores)]
        lc = replace(load_scenario("paper").learn, polish_generations=generations)
        return type(
            "Run",
            (),
            {
                "sc": type("S", (), {"learn": lc})(),
                "evaluator": type("E", (), {"history": history})(),
            },
        )()

    assert polish_run.needs_polish(run_with([-100.0, -99.0]))
    assert not polish_run.needs_polish(run_with([-100.0, 1.19]))  # all five met and kept
    assert not polish_run.needs_polish(run_with([-100.0], generations=0))
    assert not polish_run.needs_polish(run_with([]))  # nothing evaluated, nothing kept
    assert not polish_run.needs_polish(run_with([-1100.0], strikes=2))  # all struck: none kept


def test_a_run_that_kept_no_model_is_not_polished(cli, tmp_path) -> None:
    """The tiny run's models all strike (none kept): with the polish on, nothing is flown
    after SAC, and the table says why (docs/assumptions.md, "The polish")."""
    from tetherperch.learn.polish_run import SAC_POLICY

    out = tmp_path / "run"
    args = [x for kv in _sets() for x in ("--set", kv)]
    run = cli(
        "train", "--out", str(out), "--timesteps", "800", "--seed", "3", "--no-progress", *args
    )
    assert run.code == 0, run.stderr
    assert "none: no model kept to polish" in run.stdout
    info = json.loads((out / "training.json").read_text())
    assert info["best_path"] is None and info["polish_generations"] == 0
    assert [h.get("polish_generation", 0) for h in info["history"]] == [0, 0]
    assert not (out / SAC_POLICY).exists()


def test_polish_settings_are_checked(cli, tmp_path) -> None:
    for bad, words in [
        ("learn.polish_pairs=0", "learn.polish_pairs = 0"),
        ("learn.polish_randomised_episodes=100000", "learn.polish_randomised_episodes"),
        ("learn.polish_widen=0.5", "learn.polish_widen"),
        ("learn.polish_generations=-1", "learn.polish_generations"),
    ]:
        r = cli("train", "--out", str(tmp_path / "x"), "--set", bad)
        assert r.code == 2 and words in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "x").exists()


def test_the_model_card_says_when_a_policy_was_polished(tmp_path) -> None:
    from importlib import resources

    from tetherperch.learn.card import model_card

    info = json.loads((resources.files("tetherperch") / "policies" / "flip_sac.json").read_text())
    assert not info.get("polish_generations")  # the shipped policy is SAC's alone (seed 6)
    plain = model_card(info, tmp_path / "a.md").read_text()
    assert "polished by the evolution strategy" not in plain
    card = model_card({**info, "polish_generations": 30, "polish_s": 41.0}, tmp_path / "b.md")
    assert "for 30 generations, 41 s" in card.read_text()
