"""The Gymnasium environments (usvtrack.gym): API conformance, seeding, vector = N singles,
observation and reward definitions, residual mode, rendering, the training example."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import usvtrack as ut  # noqa: E402
import usvtrack.gym as ug  # noqa: E402
from usvtrack._jit import DISABLED  # noqa: E402
from usvtrack.errors import ConfigError, UsvtrackError  # noqa: E402

from conftest import ROOT  # noqa: E402

#: The tests use the general compiled loop (identical results; no per-combination compile).
FAST = dict(loop="generic")
SHORT = ut.load_scenario(ug.DEFAULT_SCENARIO).updated({"simulation.t_end": 3.0})


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ug.ENV_ID, scenario=SHORT.to_dict(), **FAST)
    check_env(env.unwrapped)
    env.close()


def test_make_vec_returns_the_compiled_vector_env():
    envs = gymnasium.make_vec(ug.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                              scenario=SHORT.to_dict(), **FAST)
    assert isinstance(envs, ug.TrackingVectorEnv) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert envs.single_observation_space == gymnasium.make(ug.ENV_ID, scenario=SHORT, **FAST).observation_space


def _episodes(env, actions):
    """Step a single env through ``actions`` with next-step autoreset, as a vector env does."""
    out = []
    done = False
    for a in actions:
        if done:
            obs, _ = env.reset()
            out.append((obs, 0.0, False, False))
            done = False
        else:
            obs, rew, term, trunc, _ = env.step(a)
            out.append((obs, rew, term, trunc))
            done = term or trunc
    return out


def test_vector_env_equals_single_envs_stepped_one_by_one():
    n, seed = 3, 11
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(75, n, 3))     # 30-step episodes: two autoresets
    envs = ug.TrackingVectorEnv(num_envs=n, scenario=SHORT, **FAST)
    obs, _ = envs.reset(seed=seed)
    got = [envs.step(a) for a in actions]
    for i in range(n):
        env = ug.TrackingEnv(scenario=SHORT, **FAST)
        obs_i, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], obs_i)
        for t, (o, r, term, trunc) in enumerate(_episodes(env, actions[:, i])):
            np.testing.assert_array_equal(got[t][0][i], o)
            assert got[t][1][i] == r and got[t][2][i] == term and got[t][3][i] == trunc
    truncations = np.array([g[3] for g in got])
    assert truncations.sum() >= n           # episodes ended and were reset


def test_same_seed_same_episode_other_seed_not():
    env = ug.TrackingEnv(scenario=SHORT, **FAST)

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        rng = np.random.default_rng(5)
        while True:
            obs, r, term, trunc, _ = env.step(rng.uniform(-0.3, 0.3, 3))
            rows.append(np.append(obs, r))
            if term or trunc:
                return np.concatenate(rows)
    a, b, c = episode(4), episode(4), episode(5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_seed_reaches_sensors_and_environment_seeds():
    env = ug.TrackingEnv(scenario=SHORT, **FAST)
    seen = []
    for seed in (1, 1, 2):
        obs, _ = env.reset(seed=seed)
        seen.append((*env.fleet.seeds[0], *obs))
    assert seen[0] == seen[1] and seen[0] != seen[2]
    assert seen[0][0] != seen[0][1]              # sensors and environment get their own seeds
    assert env.fleet._quick                      # resets rebuild the rows as prepare() does


def test_observation_and_reward_by_hand():
    """Body-frame errors (G1), velocities, preview (G2) and reward (G4) recomputed in NumPy."""
    env = ug.TrackingEnv(scenario=SHORT, preview=2, preview_dt=0.5, reward_weights=(1.0, 2.0, 0.5),
                         effort_weight=0.1, **FAST)
    env.reset(seed=3)
    a = np.array([0.2, -0.5, 0.1])
    obs, reward, *_ = env.step(a)
    f = env.fleet
    x, t = f.S[0][0], f.k[0] * f.h
    ref = SHORT.reference.evaluate(np.array([t, t + 0.5, t + 1.0]))[0]
    c, s = math.cos(x[2]), math.sin(x[2])
    Rt = np.array([[c, s], [-s, c]])
    e = Rt @ (x[:2] - ref[0, :2])
    wrap = lambda v: (v + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    expected = [*e, wrap(x[2] - ref[0, 2]), *x[3:6]]
    for j in (1, 2):
        expected += [*(Rt @ (ref[j, :2] - x[:2])), wrap(ref[j, 2] - x[2])]
    np.testing.assert_allclose(obs, expected, rtol=0, atol=1e-12)
    assert reward == pytest.approx(-(abs(e[0]) + 2 * abs(e[1]) + 0.5 * abs(expected[2])) - 0.1 * a @ a,
                                   rel=1e-12)
    assert t == pytest.approx(f.period)


def test_residual_action_adds_to_the_base_controllers_tau():
    """With residual=True and a zero action the boat runs the scenario's own controller: the same
    states as simulate() at every control instant."""
    sc = SHORT.updated({"vessel.tau_max": [1e3, 1e3, 1e3]})
    env = ug.TrackingEnv(scenario=sc, residual=True, initial_spread=(0, 0, 0, 0), **FAST)
    env.reset(seed=0)
    res = ut.simulate(sc.updated({"simulation.log_every": 10}))
    for i in range(1, 11):
        env.step(np.zeros(3))
        x = env.fleet.S[0][0]
        np.testing.assert_allclose(x, [res[n][i] for n in ("x", "y", "psi", "u", "v", "r")],
                                   rtol=0, atol=1e-12)
    # a nonzero action shifts the commanded tau by exactly action * scale
    tau_c_before = env.fleet.S[6][0].copy()
    env2 = ug.TrackingEnv(scenario=sc, residual=True, initial_spread=(0, 0, 0, 0), **FAST)
    env2.reset(seed=0)
    for _ in range(10):
        env2.step(np.zeros(3))
    env.step(np.zeros(3))
    env2.step(np.array([0.5, 0.0, -0.25]))
    np.testing.assert_allclose(env2.fleet.S[6][0] - env.fleet.S[6][0], [500.0, 0.0, -250.0], atol=1e-9)
    assert not np.array_equal(tau_c_before, env.fleet.S[6][0])


def test_leaving_the_corridor_terminates_with_the_bound_penalty():
    env = ug.TrackingEnv(scenario=SHORT, corridor=0.3, **FAST)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        obs, r, term, trunc, _ = env.step(np.array([-1.0, -1.0, 0.0]))   # astern, away
        if term or trunc:
            break
    assert term and not trunc
    f = env.fleet
    bound = 1.0 * 0.3 + 1.0 * 0.3 + 0.5 * math.pi + 3 * 0.01
    assert r == pytest.approx(-bound * (f.steps - steps + 1))
    assert env.observation_space.contains(obs)      # clipped to the declared bounds
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(3))


def test_truncation_at_the_horizon():
    env = ug.TrackingEnv(scenario=SHORT, **FAST)
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        *_, term, trunc, info = env.step(np.zeros(3))
        if term or trunc:
            break
    assert trunc and not term and n == 30 and info["t"] == pytest.approx(3.0)


def test_a_boat_past_its_horizon_is_left_as_it_is():
    """The batch stepper skips a boat whose steps are used up (it once looped without end)."""
    from usvtrack.gym.core import Fleet, Options

    fleet = Fleet(SHORT, 2, Options(**FAST))
    rng = np.random.default_rng(0)
    for r in range(2):
        fleet.reset_row(r, rng)
    for _ in range(fleet.steps):
        fleet.step(np.zeros((2, 3)))
    assert fleet.truncated.all() and (fleet.k == fleet.n_total).all()
    fleet.k[1] += fleet.m                     # boat 1 beyond the horizon
    before = [a.copy() for a in fleet.S]
    fleet.step(np.zeros((2, 3)))
    for a, b in zip(fleet.S, before):
        np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.skipif(DISABLED, reason="the specialised loop needs the JIT")
def test_the_one_call_step_equals_the_general_stepper():
    """The default path (the specialised stepper and the observation in one compiled call on two
    buffers) gives the general stepper's numbers bit for bit, with resets and a masked step."""
    from usvtrack.gym.core import Fleet, Options

    n = 4
    fast, slow = Fleet(SHORT, n, Options(loop="specialised")), Fleet(SHORT, n, Options(**FAST))
    assert fast._fast is not None and slow._fast is None
    actions = np.random.default_rng(5).uniform(-1, 1, size=(fast.steps, n, 3))
    for fleet in (fast, slow):
        rng = np.random.default_rng(2)
        for r in range(n):
            fleet.reset_row(r, rng)
        fleet.observe()
    mask = np.array([True, False, True, True])
    for i, a in enumerate(actions):
        for fleet in (fast, slow):
            if i == 7:
                fleet.reset_row(2, np.random.default_rng(9))
            fleet.step(a, mask if i == 5 else None)
        for name in ("obs", "reward", "terminated", "truncated", "k", "ACC", "status"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
        for x, y in zip(fast.S, slow.S):
            np.testing.assert_array_equal(x, y)
    m, n_total = fast.m, fast.n_total       # boat 1 skipped one step, boat 2 restarted at step 7
    np.testing.assert_array_equal(fast.k, [n_total, n_total - m, n_total - 7 * m, n_total])


@pytest.mark.parametrize("action", [np.array([1.5, 0, 0]), np.array([np.nan, 0, 0]), np.zeros(2), "a"])
def test_action_outside_the_space_raises(action):
    env = ug.TrackingEnv(scenario=SHORT, **FAST)
    env.reset(seed=0)
    with pytest.raises(gymnasium.error.InvalidAction) as info:
        env.step(action)
    assert isinstance(info.value, UsvtrackError) and "\n" not in str(info.value)


def test_bad_options_give_one_line_errors():
    with pytest.raises(ConfigError, match="corridor"):
        ug.TrackingEnv(scenario=SHORT, corridor=-1.0, **FAST)
    with pytest.raises(ConfigError, match="action_scale"):
        ug.TrackingEnv(scenario=SHORT.updated({"vessel.tau_max": [math.inf] * 3}), **FAST)
    with pytest.raises(ConfigError, match="controller.rate"):
        ug.TrackingEnv(scenario=SHORT.updated({"controller.rate": "every_step"}), **FAST)
    with pytest.raises(ConfigError, match="observe_estimate"):
        ug.TrackingEnv(scenario=SHORT, observe_estimate=True, **FAST)


def test_observer_estimate_in_the_observation():
    sc = SHORT.updated({"observer": {"kind": "ptc_smo", "beta1": 5.0, "Td1": 3.0}})
    env = ug.TrackingEnv(scenario=sc, observe_estimate=True, residual=True, **FAST)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6 + 9 + 3,)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(3))
    o = sc.observer.theta_index
    np.testing.assert_array_equal(obs[-3:], env.fleet.S[3][0, o:o + 3])


def test_render_draws_an_rgb_frame():
    env = ug.TrackingEnv(scenario=SHORT, render_mode="rgb_array", **FAST)
    env.reset(seed=0)
    env.step(np.zeros(3))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10     # something is drawn


def test_training_example_improves_on_the_base_controller():
    """A few CEM iterations already find a residual policy that beats the base controller on the
    training episodes (the held-out comparison of a full run is in docs/gym.md)."""
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "train_residual.py"), "--iterations", "2",
                          "--population", "8", "--t-end", "6", "--loop", "generic"],
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    base, best = (float(v) for v in lines[-2].split("training return: base ")[1].split(", best "))
    assert best > base
    held = [float(v) for v in lines[-1].split("held-out return: base ")[1].split(", residual ")]
    assert all(math.isfinite(v) and v < 0 for v in held)
