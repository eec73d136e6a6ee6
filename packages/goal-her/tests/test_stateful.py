"""A Hypothesis state machine drives the buffer against a trivial model: a list of episodes."""

from __future__ import annotations

import os
import tempfile
from typing import Any

import numpy as np
import pytest
from goal_her_strategies import (
    compute_reward,
    compute_terminated,
    episode_lengths,
    make_episode,
    toy_buffer,
)
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from goal_her import HerReplayBuffer

CAPACITY = 40
MAX_STEPS = 12
N_ENVS = 2


class BufferMachine(RuleBasedStateMachine):
    """Model: every episode ever completed, in order. The buffer must hold a suffix of it."""

    def __init__(self) -> None:
        super().__init__()
        self.rng = np.random.default_rng(0)
        self.buf = toy_buffer(CAPACITY, MAX_STEPS)
        self.episodes: list[dict[str, Any]] = []  # the model
        self.running: list[dict[str, Any] | None] = [None] * N_ENVS
        self.running_t = [0] * N_ENVS
        self.next_id = 0
        self.seed_n = 0

    @initialize(seed=st.integers(0, 2**16))
    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def _new_episode(self, steps: int, collide: bool = False) -> dict[str, Any]:
        ep = make_episode(self.next_id, steps, self.rng, collide=collide)
        self.next_id += 1
        return ep

    @rule(steps=episode_lengths, collide=st.booleans())
    def add_episode(self, steps: int, collide: bool) -> None:
        ep = self._new_episode(steps, collide)
        self.buf.add_episode(**ep)
        self.episodes.append(ep)

    @rule(lengths=st.tuples(episode_lengths, episode_lengths))
    def step_parallel_episodes(self, lengths: tuple[int, int]) -> None:
        for i in range(N_ENVS):
            if self.running[i] is None:
                self.running[i] = self._new_episode(lengths[i])
                self.running_t[i] = 0
        # one step of each running episode; an episode that ends is added whole, so whole
        # episodes of parallel envs interleave in the order they end
        for i, ep in enumerate(self.running):
            assert ep is not None
            self.running_t[i] += 1
            if self.running_t[i] == len(ep["reward"]):
                self.buf.add_episode(**ep)
                self.episodes.append(ep)
                self.running[i] = None

    @rule()
    def save_and_load(self) -> None:
        fd, path = tempfile.mkstemp(suffix=".npz")
        os.close(fd)
        try:
            self.buf.save(path)
            self.buf = HerReplayBuffer.load(
                path, compute_reward=compute_reward, compute_terminated=compute_terminated
            )
        finally:
            os.remove(path)

    def _stored(self) -> list[dict[str, Any]]:
        return self.episodes[len(self.episodes) - self.buf.num_episodes :]

    @invariant()
    def stores_a_suffix_of_whole_episodes(self) -> None:
        stored = self._stored()
        assert len(self.buf) == sum(len(e["reward"]) for e in stored)
        assert self.buf.num_states == sum(len(e["obs"]) for e in stored)
        assert self.buf.num_states <= CAPACITY
        if self.episodes:
            assert self.buf.num_episodes >= 1  # the newest episode is always kept
        # Overwriting wastes less than one episode: the next-older episode would not have fitted.
        older = len(self.episodes) - self.buf.num_episodes - 1
        if older >= 0:
            assert self.buf.num_states + len(self.episodes[older]["obs"]) > CAPACITY - (
                MAX_STEPS + 1
            )

    @invariant()
    def episodes_reads_back_the_stored_episodes_in_order(self) -> None:
        stored = self._stored()
        read = list(self.buf.episodes())
        assert len(read) == len(stored)
        for got, ep in zip(read, stored, strict=True):
            assert len(got) == len(ep["reward"])
            for name in ("obs", "action", "reward", "cost", "terminated", "truncated", "collision"):
                np.testing.assert_array_equal(getattr(got, name), ep[name], err_msg=name)
            np.testing.assert_array_equal(got.goal, ep["desired_goal"])

    @precondition(lambda self: len(self.buf) > 0)
    @invariant()
    def samples_exist_in_the_model_and_relabel_correctly(self) -> None:
        stored = {int(e["obs"][0, 0]): e for e in self._stored()}
        batch = self.buf.sample(min(len(self.buf), 32), self.rng)
        for i in range(len(batch)):
            ep_id, t = int(batch.obs[i, 0]), int(batch.obs[i, 1])
            assert ep_id in stored, "sampled a transition of an episode that is not stored"
            ep = stored[ep_id]
            np.testing.assert_array_equal(batch.obs[i], ep["obs"][t])
            np.testing.assert_array_equal(batch.next_obs[i], ep["obs"][t + 1])
            np.testing.assert_array_equal(batch.action[i], ep["action"][t])
            assert batch.cost[i] == ep["cost"][t], "cost must be kept through relabelling"
            goal = batch.goal[i]
            if goal[0] == -1:  # the episode's own goal
                np.testing.assert_array_equal(goal, ep["desired_goal"])
            elif int(goal[0]) == ep_id and goal[1] > t:
                pass  # a future state of the same episode (or a random one that happens to be)
            else:  # a random stored state
                assert int(goal[0]) in stored
                src = stored[int(goal[0])]
                np.testing.assert_array_equal(goal, src["obs"][int(goal[1])])
            info = {"collision": np.array([ep["collision"][t]]), "cost": np.array([ep["cost"][t]])}
            expected_reward = compute_reward(batch.next_obs[i : i + 1], goal[None], info)[0]
            expected_term = compute_terminated(batch.next_obs[i : i + 1], goal[None], info)[0]
            assert batch.reward[i] == expected_reward
            assert batch.terminated[i] == expected_term
        # n-step returns of the same draws, against a step-by-step reference on the model
        gamma, n = 0.9, 3
        multi = self.buf.sample(
            len(batch), np.random.default_rng(self.seed_n), n_step=n, gamma=gamma
        )
        one = self.buf.sample(len(batch), np.random.default_rng(self.seed_n))
        self.seed_n += 1
        np.testing.assert_array_equal(multi.obs, one.obs)
        np.testing.assert_array_equal(multi.goal, one.goal)
        assert multi.discount is not None
        for i in range(len(multi)):
            ep_id, t = int(multi.obs[i, 0]), int(multi.obs[i, 1])
            ep, goal = stored[ep_id], multi.goal[i][None]
            ret = cst = 0.0
            disc, k = 1.0, 0
            while True:
                info = {
                    "collision": ep["collision"][t + k : t + k + 1],
                    "cost": ep["cost"][t + k : t + k + 1],
                }
                r = compute_reward(ep["obs"][t + k + 1][None], goal, info)[0]
                term = bool(compute_terminated(ep["obs"][t + k + 1][None], goal, info)[0])
                if ep["collision"][t + k]:
                    r, term = ep["reward"][t + k], bool(ep["terminated"][t + k])
                ret += disc * r
                cst += disc * ep["cost"][t + k]
                disc *= gamma
                k += 1
                if term or k == n or t + k == len(ep["reward"]):
                    break
            assert multi.reward[i] == pytest.approx(ret, rel=1e-5, abs=1e-4)
            assert multi.cost[i] == pytest.approx(cst, rel=1e-5, abs=1e-5)
            assert multi.discount[i] == pytest.approx(disc, rel=1e-5)
            np.testing.assert_array_equal(multi.next_obs[i], ep["obs"][t + k])
            assert multi.terminated[i] == term
            assert multi.truncated[i] == (bool(ep["truncated"][t + k - 1]) and not term)
        states = self.buf.sample_states(16, self.rng)
        for s in states:
            assert int(s[0]) in stored


BufferMachine.TestCase.settings = BufferMachine.TestCase.settings  # profile from conftest
TestBufferMachine = BufferMachine.TestCase
