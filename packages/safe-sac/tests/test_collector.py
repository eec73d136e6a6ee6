"""The collector and its episode staging: whole episodes out, in every autoreset mode."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_testenvs import counting_vec

from goal_her import HerReplayBuffer, RelabelFractions
from safe_sac.collector import Collector, EpisodeStaging, StagedEpisode


def _random_policy(state: np.ndarray, goal: np.ndarray, eps: Any) -> np.ndarray:
    return np.zeros((len(state), 1), np.float32)


class _Sink:
    def __init__(self) -> None:
        self.episodes: list[tuple[StagedEpisode, bool, bool]] = []

    def __call__(self, episode: StagedEpisode, terminated: bool, truncated: bool) -> None:
        copy = StagedEpisode(*(np.array(a, copy=True) for a in episode))
        self.episodes.append((copy, terminated, truncated))


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_every_episode_comes_out_whole_with_its_final_cost(mode: str) -> None:
    collector = Collector(
        counting_vec(3, mode=mode), max_episode_steps=12, action_rng=np.random.default_rng(0)
    )
    sink = _Sink()
    collector.reset_all(seed=1)
    produced = [collector.step(_random_policy, sink, warmup=k % 2 == 0) for k in range(60)]
    assert sum(len(stats) for _, stats in produced) == len(sink.episodes) > 10
    for episode, terminated, truncated in sink.episodes:
        uid, t = episode.states[:, 0], episode.states[:, 1]
        assert np.all(uid == uid[0]), "no episode crosses a reset"
        np.testing.assert_array_equal(t, np.arange(len(t)))
        assert episode.costs[-1] == 1.0 and np.all(episode.costs[:-1] == 0.0)
        assert terminated != truncated
    # transitions counted = staged steps of finished and running episodes
    running = int(collector.staging.length.sum())
    assert sum(n for n, _ in produced) == sum(len(e.actions) for e, _, _ in sink.episodes) + running
    before = len(sink.episodes)
    open_envs = int(np.count_nonzero((collector.staging.length > 0) & ~collector.pending_reset))
    collector.cut_running(sink)
    cut = sink.episodes[before:]
    assert len(cut) == open_envs and all(trunc and not term for _, term, trunc in cut)
    assert collector.staging.length[~collector.pending_reset].sum() == 0


def test_stats_are_the_logged_episode_numbers() -> None:
    collector = Collector(
        counting_vec(2, collisions=True), max_episode_steps=12, action_rng=np.random.default_rng(3)
    )
    sink = _Sink()
    collector.reset_all(seed=0)
    stats = []
    for _ in range(40):
        stats += collector.step(_random_policy, sink)[1]
    for s, (episode, _, _) in zip(stats, sink.episodes, strict=True):
        assert s.length == len(episode.actions)
        assert s.episode_return == pytest.approx(float(episode.rewards.sum()))
        assert s.episode_cost == float(episode.costs.sum())
        assert s.collision == float(episode.collisions.any())
        assert not (s.success and s.collision)


@given(lengths=st.lists(st.tuples(st.integers(1, 9), st.integers(1, 9)), min_size=1, max_size=5))
def test_interleaved_staging_stores_what_add_episode_stores(
    lengths: list[tuple[int, int]],
) -> None:
    """Two envs whose episodes end at different steps: committing each staged episode when it
    ends gives the buffer that adding the same episodes whole, in the order they end, gives."""
    rng = np.random.default_rng(len(lengths))
    d, a, limit = 3, 2, 9

    def episode(steps: int) -> dict[str, np.ndarray]:
        return {
            "obs": rng.normal(size=(steps + 1, d)).astype(np.float32),
            "action": rng.uniform(-1, 1, (steps, a)).astype(np.float32),
            "reward": rng.normal(size=steps).astype(np.float32),
            "cost": rng.integers(0, 2, steps).astype(np.float32),
            "goal": rng.normal(size=d).astype(np.float32),
        }

    queues = [[episode(n) for n in column] for column in zip(*lengths, strict=True)]
    staging = EpisodeStaging(2, limit, d, a, d)
    staged, whole = (
        HerReplayBuffer(500, d, a, max_episode_steps=limit, relabel=RelabelFractions(1, 0, 0))
        for _ in range(2)
    )
    current = [q.pop(0) for q in queues]
    for i in range(2):
        mask = np.arange(2) == i
        staging.start(
            mask, np.stack([current[i]["obs"][0]] * 2), np.stack([current[i]["goal"]] * 2)
        )
    while any(e is not None for e in current):
        active = np.array([i for i in range(2) if current[i] is not None])
        t = staging.length.copy()
        rows = {
            key: np.stack(
                [
                    current[i][key][t[i] + (key == "obs")]
                    if current[i] is not None
                    else np.zeros_like(current[active[0]][key][0])
                    for i in range(2)
                ]
            )
            for key in ("obs", "action", "reward", "cost")
        }
        flags = np.zeros(2, bool)
        staging.append(
            active, rows["action"], rows["reward"], rows["cost"], flags, rows["obs"], flags
        )
        for i in active:
            ep = current[i]
            assert ep is not None
            steps = len(ep["action"])
            if staging.length[i] < steps:
                continue
            done = np.arange(steps) == steps - 1
            got = staging.episode(int(i))
            staged.add_episode(*got[:4], done, np.zeros(steps, bool), got.goal)
            whole.add_episode(
                ep["obs"],
                ep["action"],
                ep["reward"],
                ep["cost"],
                done,
                np.zeros(steps, bool),
                ep["goal"],
            )
            staging.length[i] = 0
            current[i] = queues[i].pop(0) if queues[i] else None
            nxt = current[i]
            if nxt is not None:
                mask = np.arange(2) == i
                staging.start(mask, np.stack([nxt["obs"][0]] * 2), np.stack([nxt["goal"]] * 2))
    assert len(staged) == len(whole) == sum(a + b for a, b in lengths)
    for x, y in zip(staged.episodes(), whole.episodes(), strict=True):
        for name in ("obs", "action", "reward", "cost", "terminated", "goal"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)


def test_staging_refuses_an_episode_past_its_limit() -> None:
    staging = EpisodeStaging(1, 2, 1, 1, 0)
    one = np.zeros((1, 1), np.float32)
    staging.start(np.ones(1, bool), one, np.zeros((1, 0), np.float32))
    for _ in range(2):
        staging.append(
            np.arange(1), one, np.zeros(1), np.zeros(1), np.zeros(1, bool), one, np.zeros(1, bool)
        )
    with pytest.raises(ValueError, match="env 0 ran more than max_episode_steps=2"):
        staging.append(
            np.arange(1), one, np.zeros(1), np.zeros(1), np.zeros(1, bool), one, np.zeros(1, bool)
        )


def test_collector_state_round_trip_and_shape_check() -> None:
    collector = Collector(
        counting_vec(2), max_episode_steps=12, action_rng=np.random.default_rng(0)
    )
    collector.reset_all(seed=0)
    collector.step(_random_policy, _Sink(), warmup=True)
    state = collector.state()
    other = Collector(counting_vec(2), max_episode_steps=12, action_rng=np.random.default_rng(9))
    other.load_state(state, "here")
    assert other.warm_step == 1 and np.array_equal(other.warm_action, collector.warm_action)  # type: ignore[arg-type]
    assert other.action_rng.random() == collector.action_rng.random()
    with pytest.raises(ValueError, match="here: warm_action has shape"):
        other.load_state({**state, "warm_action": [[0.0]]}, "here")
