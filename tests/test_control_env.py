"""The Gymnasium environment ``spinewalk/Walker-v0`` (spinewalk.control.env; docs/how-to/control.md):
Gymnasium's own checker, determinism under a seed, the level-walker episode against the plain
run, the continuous mode, and a vector environment of walkers in parallel processes."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

import spinewalk as sw

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from spinewalk.control.env import WalkerEnv  # noqa: E402


def _episode(env, seed, actions=None, n=None):
    """Observations and rewards of one episode (zero actions, or ``actions`` in turn)."""
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    k = 0
    while True:
        a = np.zeros(env.action_space.shape) if actions is None else actions[k % len(actions)]
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        k += 1
        if term or trunc or (n is not None and k >= n):
            return np.array(out), np.array(rewards), term


@pytest.mark.parametrize("kwargs", [{}, {"mode": "continuous", "control_dt": 0.05}],
                         ids=["event", "continuous"])
def test_the_environment_passes_gymnasiums_checker_without_warnings(kwargs):
    """check_env raises on an API violation and warns on anything doubtful (unbounded or
    non-normalised spaces, observations outside their box, non-determinism under a seed)."""
    env = gym.make("spinewalk/Walker-v0", **kwargs).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_the_id_is_registered_by_import_spinewalk_when_gymnasium_comes_later():
    """In a fresh process, importing spinewalk first and gymnasium after registers the id, and
    spinewalk alone does not import gymnasium (its start-up stays quick)."""
    code = ("import sys, spinewalk; assert 'gymnasium' not in sys.modules; import gymnasium; "
            "print('spinewalk/Walker-v0' in gymnasium.registry)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_an_episode_is_a_function_of_its_seed_on_rough_ground():
    """Same seed, same actions: the same observations and rewards to the bit; another seed draws
    another terrain, and the walker's steps differ."""
    env = WalkerEnv(terrain_sigma=0.003, max_steps=12)
    actions = np.random.default_rng(5).uniform(-1, 1, (12,) + env.action_space.shape)
    a = _episode(env, 11, actions)
    b = _episode(env, 11, actions)
    c = _episode(env, 12, actions)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    n = min(len(a[0]), len(c[0]))
    assert not np.array_equal(a[0][:n], c[0][:n])


def test_the_level_walker_episode_is_spinewalk_simulate_preset_level_walker():
    """An episode of zero actions (the preset's own strokes) to the run's t_end is the run of
    ``spinewalk simulate --preset level-walker``: the same touchdowns and final state to the bit,
    so the same summary to every digit; its rewards sum to the hubs' progress minus W+ / (M g)."""
    env = WalkerEnv("level-walker")
    obs, rewards, terminated = _episode(env, 0)
    assert not terminated
    episode = env.trajectory()
    run = sw.simulate(sw.preset("level-walker"))
    assert np.array_equal(episode.raw.events, run.raw.events)
    assert np.array_equal(episode.raw.y_final, run.raw.y_final)
    assert episode.summary() == run.summary()
    w = run.config.walker
    expected = run.distance_m - run.actuator_work[0] / (2 * (w.m + w.m_l) * w.g)
    # The per-step sums telescope to the whole run's: rounding only (~200 terms of ~0.1).
    assert rewards.sum() == pytest.approx(expected, rel=0, abs=1e-12)


def test_the_continuous_mode_holds_the_action_for_control_dt():
    """Each step of the continuous mode lasts control_dt; with zero actions it is the plain run
    (its strokes are the preset's), up to the integration error of restarting at each decision."""
    env = WalkerEnv("level-walker", mode="continuous", control_dt=0.1, max_steps=50)
    env.reset(seed=0)
    for k in range(50):
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        assert info["t_s"] == pytest.approx(0.1 * (k + 1), abs=1e-9)
        if term or trunc:
            break
    assert trunc and not term
    run = sw.simulate(sw.preset("level-walker", t_end=5.0), output_rate=0)
    episode = env.trajectory()
    assert episode.n_steps(1) == run.n_steps(1)
    # The runs split at the decisions stop on the interval ends, so their steps differ: both are
    # within the integrator's tolerance of the exact flow (rtol = 1e-10 over a stable gait).
    assert np.allclose(episode.raw.y_final[:8], run.raw.y_final[:8], rtol=0, atol=1e-6)


def test_a_vector_environment_runs_walkers_in_parallel_processes():
    """gymnasium.make_vec in async mode: each walker's episode is the single environment's with
    its seed."""
    kwargs = dict(terrain_sigma=0.003, max_steps=5)
    venv = gym.make_vec("spinewalk/Walker-v0", num_envs=2, vectorization_mode="async",
                        **kwargs)
    try:
        obs, _ = venv.reset(seed=[21, 22])
        rows = [obs]
        for _ in range(3):
            obs, *_ = venv.step(np.zeros(venv.action_space.shape))
            rows.append(obs)
    finally:
        venv.close()
    single = [_episode(WalkerEnv(**kwargs), s, n=3)[0] for s in (21, 22)]
    for i in range(2):
        assert np.array_equal(np.array([r[i] for r in rows]), single[i])


def test_bad_environment_arguments_name_the_field():
    with pytest.raises(sw.ParameterError, match="mode"):
        WalkerEnv(mode="hourly")
    with pytest.raises(sw.ParameterError, match="A_top"):
        WalkerEnv("level-walker-hinge", controls=("A_top",))
