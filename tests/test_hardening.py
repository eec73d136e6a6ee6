"""Fault and bad-input suite (issue 31): every hostile input gets a clear error naming it,
untrusted run folders are inert, nothing invalid is silently accepted.

Sections: env geometry and actions (defects 1, 6), JSON files (7), run folders (2, 8), buffer
files (3, 4), resume and TensorBoard (5), Ctrl-C (9), the CLI (10). The Hypothesis fuzzers have a
fixed, small example budget; the counts (cases, clear errors, accepted) are printed at the end of
the session by ``tests/conftest.py``.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from hardening_tally import accepted, refused, refused_or_accepted
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from script_modules import APPS, load_app

import safenav_envs
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.vector import PolampVectorEnv

FUZZ = settings(
    max_examples=25,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
"""The fuzzers' fixed budget (CI: the whole suite in about two minutes on two cores)."""


# ------------------------------------------------------------------ 1. geometry
@pytest.fixture(scope="module")
def polamp() -> PolampEnv:
    return PolampEnv(level=1)


@pytest.mark.parametrize(
    "start", [(100.0, 100.0, 0.0), (85.0, 20.0, 0.0), (-50.0, 20.0, 0.0), (20.0, 1e6, 0.0)]
)
def test_polamp_start_outside_the_world_is_refused(polamp: PolampEnv, start: tuple) -> None:
    good = polamp.validation_tasks()[0]
    task = {"start": start, "goal": good.goal}
    refused(lambda: polamp.reset(options={"task": task}), r"options\['task'\]\.start", "world")
    refused(lambda: gym.make("SafeNav/PolampLevel1-v0", tasks=[task]), r"tasks\[0\]\.start")
    bad_goal = {"start": good.start, "goal": start}
    refused(lambda: polamp.reset(options={"task": bad_goal}), r"\.goal", "world")
    refused(lambda: PolampVectorEnv(2, tasks=[good, bad_goal]), r"tasks\[1\]\.goal")


def test_polamp_start_inside_an_obstacle_is_refused(polamp: PolampEnv) -> None:
    x, y = polamp.world.obstacles[0, :2]
    good = polamp.validation_tasks()[0]
    task = {"start": (float(x), float(y), 0.0), "goal": good.goal}
    refused(lambda: polamp.reset(options={"task": task}), "collides")


def test_polamp_task_numbers_are_checked(polamp: PolampEnv) -> None:
    good = polamp.validation_tasks()[0].to_dict()
    for field, value in (
        ("start", [10**400, 2.0, 0.0]),
        ("start", ["a", 2.0, 0.0]),
        ("goal", [1.0, 2.0]),
        ("pattern", 1e300),
        ("pattern", "x"),
        ("route_length", [1]),
    ):
        task = {**good, field: value}
        refused(lambda task=task: polamp.reset(options={"task": task}), field)


def test_a_car_never_leaves_the_world_without_a_collision() -> None:
    """Built at the edge of a huge custom world and pushed out through the thick walls by hand:
    the body centre outside the world is a collision wherever it is."""
    env = PolampEnv(level=1)
    sim = env.sim
    x_min, _y_min, x_max, y_max = env.world.bounds
    far = np.array([[x_max + 100, 20.0, 0.0], [x_min - 50, 20.0, 0.0], [20.0, y_max + 1e4, 1.0]])
    assert sim.sense(far).collision.all()
    for pose in far:
        assert sim.sense(pose[None]).collision[0]
    inside = np.array([t.start for t in env.validation_tasks()])
    assert not sim.sense(inside).collision.any()


@pytest.fixture(scope="module")
def sweep() -> gym.Env:
    return gym.make("SafeNav/SweepGoal-v0")


def test_goal_task_start_in_a_hazard_or_outside_the_arena_is_refused(sweep: gym.Env) -> None:
    from safenav_envs.safety_gym.task import GoalTask

    good = sweep.unwrapped.validation_tasks()[0]
    hazard = good.hazards[0]
    cases = {
        "start in a hazard": (
            GoalTask.make(good.hazards, hazard + 0.05, 0.0, good.goal_xy),
            "hazard 0",
        ),
        "goal in a hazard": (GoalTask.make(good.hazards, good.start_xy, 0.0, hazard), "goal_xy"),
        "start outside": (GoalTask.make(good.hazards, (5.0, 0.0), 0.0, good.goal_xy), "arena"),
        "goal outside": (GoalTask.make(good.hazards, good.start_xy, 0.0, (0.0, -9.0)), "arena"),
    }
    for task, needle in cases.values():
        refused(lambda task=task: sweep.reset(options={"task": task}), needle)
    accepted(lambda: sweep.reset(options={"task": good}))


# ------------------------------------------------------------------ 6. actions
def test_polamp_actions_need_their_exact_shape() -> None:
    vec = PolampVectorEnv(3)
    vec.reset(seed=0)
    refused(lambda: vec.step(np.zeros((2, 3))), r"shape \(3, 2\)", r"\(2, 3\)")
    refused(lambda: vec.step(np.zeros(6)), r"shape \(3, 2\)")
    accepted(lambda: vec.step(np.zeros((3, 2))))
    env = PolampEnv(level=1)
    env.reset(seed=0)
    for shape in ((1, 2), (2, 1), (1, 1, 2)):
        refused(lambda shape=shape: env.step(np.zeros(shape)), r"shape \(2,\)")
    accepted(lambda: env.step(np.zeros(2)))
    accepted(lambda: env.step([0.5, -0.5]))


@FUZZ
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=7),
)
def test_fuzz_polamp_actions(values: list[float]) -> None:
    env = _FUZZ_ENV
    env.reset(seed=0)
    ok = refused_or_accepted(lambda: env.step(np.asarray(values)), "action")
    assert ok == (len(values) == 2 and all(math.isfinite(v) for v in values))


_FUZZ_ENV = PolampEnv(level=1)


@FUZZ
@given(
    x=st.floats(-200, 200),
    y=st.floats(-200, 200),
    theta=st.floats(-4, 4),
)
def test_fuzz_polamp_starts(x: float, y: float, theta: float) -> None:
    """A start is accepted only where the whole body lies inside the world, off the obstacles."""
    env = _FUZZ_ENV
    goal = env.validation_tasks()[0].goal
    ok = refused_or_accepted(
        lambda: env.reset(options={"task": {"start": (x, y, theta), "goal": goal}}), "start"
    )
    if ok:
        assert not env.sim.sense(np.array([[x, y, theta]])).collision[0]
        obs = env.reset(options={"task": {"start": (x, y, theta), "goal": goal}})[0]
        assert env.observation_space.contains(obs)


# ------------------------------------------------------------------ 7. map, task and level JSON
def _json_values(depth: int = 3) -> st.SearchStrategy:
    leaves = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5)
    return st.recursive(
        leaves,
        lambda kids: (
            st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4)
        ),
        max_leaves=12,
    )


def _corridors() -> dict:
    from safenav_envs.polamp.maps import load_builtin_map

    return load_builtin_map("corridors").to_dict()


def _mutate(doc: object, path: list, value: object) -> object:
    """``doc`` with one item replaced by ``value``: ``path`` picks keys / indices (wrapped)
    down to the deepest container it reaches."""
    import copy

    doc = copy.deepcopy(doc)
    node = doc
    for k, key in enumerate(path):
        if isinstance(node, dict) and node:
            name: object = sorted(node)[key % len(node)]
        elif isinstance(node, list) and node:
            name = key % len(node)
        else:
            break
        child = node[name]  # type: ignore[index]
        if k == len(path) - 1 or not (isinstance(child, dict | list) and child):
            node[name] = value  # type: ignore[index]
            break
        node = child
    return doc


@FUZZ
@given(path=st.lists(st.integers(0, 50), min_size=1, max_size=3), value=_json_values())
def test_fuzz_map_files(
    tmp_path_factory: pytest.TempPathFactory, path: list, value: object
) -> None:
    import json

    from safenav_envs.polamp.maps import PolampMap

    file = tmp_path_factory.mktemp("map") / "map.json"
    file.write_text(json.dumps(_mutate(_corridors(), path, value)))
    refused_or_accepted(lambda: PolampMap.load(file), "map|world|obstacles")


@FUZZ
@given(path=st.lists(st.integers(0, 50), min_size=1, max_size=3), value=_json_values())
def test_fuzz_task_dicts(path: list, value: object) -> None:
    env = _FUZZ_ENV
    task = _mutate(env.validation_tasks()[0].to_dict(), path, value)
    if refused_or_accepted(lambda: env.reset(options={"task": task}), r"options\['task'\]"):
        assert env.observation_space.contains(env.reset(options={"task": task})[0])


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested deeper"),
        ('{"a":' * 50 + "1" + "}" * 50, "nested deeper"),
        ("1" * 5000, "not valid JSON"),
        (
            '{"format": "safenav-polamp-map", "version": 1, "name": "x", "world": '
            '{"x_min": 0, "y_min": 0, "x_max": ' + "9" * 400 + ', "y_max": 10}, "obstacles": []}',
            r"world\.x_max",
        ),
        ("[]", "map must be a JSON object"),
        ('{"format": "safenav-polamp-map", "version": 1e400}', "map"),
    ],
)
def test_hostile_map_files_get_clear_errors(tmp_path, text: str, needle: str) -> None:
    from safenav_envs.polamp.maps import PolampMap

    file = tmp_path / "map.json"
    file.write_text(text)
    message = refused(lambda: PolampMap.load(file), needle)
    assert "map.json" in message or "map" in message


def test_hostile_level_and_task_files_get_clear_errors() -> None:
    from safenav_envs.polamp.dataset import LevelSpec, load_tasks

    level = json.loads((_DATA / "level1.json").read_text())
    for field, value in (
        ("level", 10**400),
        ("distance", [1, 10**400]),
        ("distance", "x"),
        ("patterns", [{"name": "a", "waypoints": [[0, 1e400], [1, 1]]}]),
        ("patterns", [{"name": "a"}]),
        ("patterns", 3),
        ("before_turn", [1]),
        ("clearance_margin", -1.0),
    ):
        refused(lambda doc={**level, field: value}: LevelSpec.from_dict(doc), field)
    tasks = json.loads((_DATA / "level1_validation.json").read_text())
    for value in (None, {"a": 1}, [None], [{"start": [1, 2, 10**400], "goal": [1, 2, 3]}]):
        refused(lambda doc={**tasks, "tasks": value}: load_tasks(doc), "tasks")
    refused(lambda: load_tasks([]), "task file")


_DATA = __import__("pathlib").Path(safenav_envs.__file__).parent / "polamp" / "data"


# ------------------------------------------------------------------ 3. buffer files
def _buffer(capacity: int = 200, obs_dim: int = 3) -> object:
    from goal_her import HerReplayBuffer, RelabelFractions

    buf = HerReplayBuffer(
        capacity, obs_dim, 2, max_episode_steps=10, relabel=RelabelFractions(1, 0, 0)
    )
    rng = np.random.default_rng(0)
    for steps in (4, 7, 3):
        goal = rng.normal(size=obs_dim).astype(np.float32)
        buf.add_episode(
            rng.normal(size=(steps + 1, obs_dim)).astype(np.float32),
            rng.uniform(-1, 1, (steps, 2)).astype(np.float32),
            -np.ones(steps, np.float32),
            np.zeros(steps, np.float32),
            np.eye(1, steps, steps - 1, dtype=bool)[0],
            np.zeros(steps, bool),
            goal,
        )
    return buf


def _npz_member(name: str, header_array: np.ndarray, data: bytes) -> tuple[str, bytes]:
    import io

    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, np.lib.format.header_data_from_array_1_0(header_array))
    return f"{name}.npy", f.getvalue() + data


def _add_members(path, members: list[tuple[str, bytes]], compress: bool = True) -> None:
    import zipfile

    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "a", compression=method) as zf:
        for name, payload in members:
            zf.writestr(name, payload)


def _load_buffer(path, **kwargs):  # type: ignore[no-untyped-def]
    from goal_her import HerReplayBuffer

    return HerReplayBuffer.load(path, **kwargs)


def test_buffer_extra_member_is_refused_before_it_is_decompressed(tmp_path) -> None:
    import tracemalloc

    path = tmp_path / "buffer.npz"
    _buffer().save(path)
    big = np.zeros(60_000_000 // 4, np.float32)  # 60 MB of zeros: about 60 kB deflated
    _add_members(path, [_npz_member("extra", big, big.tobytes())])
    del big
    tracemalloc.start()
    try:
        refused(lambda: _load_buffer(path), "extra.npy", "compressed")  # no zip bombs
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000, f"{peak} bytes allocated before the refusal"
    _buffer().save(path)
    small = np.zeros(1000, np.float32)
    _add_members(path, [_npz_member("extra", small, small.tobytes())], compress=False)
    refused(lambda: _load_buffer(path), "unexpected arrays", "extra")


def test_buffer_header_claiming_a_huge_shape_is_refused(tmp_path) -> None:
    path = tmp_path / "buffer.npz"
    _buffer().save(path)
    fake = np.lib.stride_tricks.as_strided(np.zeros(1, np.float32), (2**40,), (0,))
    _add_members(path, [_npz_member("extra", fake, b"")], compress=False)
    refused(lambda: _load_buffer(path), "extra", "declares")
    # the same shape claimed for a real member, through the metadata: refused by its range
    import json as _json

    with np.load(path.with_name("buffer.npz"), allow_pickle=False) as data:
        meta = _json.loads(str(data["__metadata__"]))
    for field, value in (("capacity", 2**62), ("obs_dim", -1), ("head", "x"), ("live", [10**30])):
        bad = tmp_path / f"bad_{field}.npz"
        _buffer().save(bad)
        _rewrite_buffer_meta(bad, {**meta, field: value})
        refused(lambda bad=bad: _load_buffer(bad), field)


def _rewrite_buffer_meta(path, meta: dict) -> None:  # type: ignore[no-untyped-def]
    import json as _json

    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    contents["__metadata__"] = np.array(_json.dumps(meta))
    with open(path, "wb") as f:
        np.savez(f, **contents)


def test_buffer_object_arrays_and_deep_metadata_are_refused(tmp_path) -> None:
    path = tmp_path / "buffer.npz"
    _buffer().save(path)
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    contents["obs"] = np.array([object()] * 3, dtype=object)
    with open(path, "wb") as f:
        np.savez(f, **contents)
    refused(lambda: _load_buffer(path), "obs", "objects")
    deep = tmp_path / "deep.npz"
    _buffer().save(deep)
    with np.load(deep, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    contents["__metadata__"] = np.array("[" * 100_000 + "]" * 100_000)
    with open(deep, "wb") as f:
        np.savez(f, **contents)
    refused(lambda: _load_buffer(deep), "metadata")


def test_buffer_with_overlapping_episodes_is_refused(tmp_path) -> None:
    path = tmp_path / "buffer.npz"
    _buffer().save(path)
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    contents["ep_start"] = contents["ep_start"].copy()
    contents["ep_start"][1] = 2  # the second episode now overlaps the first
    with open(path, "wb") as f:
        np.savez(f, **contents)
    refused(lambda: _load_buffer(path), "overlap|row_episode")


@FUZZ
@given(
    field=st.sampled_from(
        [
            "capacity",
            "obs_dim",
            "action_dim",
            "goal_dim",
            "max_episode_steps",
            "head",
            "wrap_end",
            "n_rows",
            "n_transitions",
            "live",
            "free_slots",
            "relabel",
            "version",
        ]
    ),
    value=_json_values(),
)
def test_fuzz_buffer_metadata(
    tmp_path_factory: pytest.TempPathFactory, field: str, value: object
) -> None:
    import json as _json

    path = tmp_path_factory.mktemp("buf") / "buffer.npz"
    buf = _buffer()
    buf.save(path)
    meta = buf._metadata()
    _rewrite_buffer_meta(path, {**meta, field: value})
    if refused_or_accepted(lambda: _load_buffer(path), "buffer.npz"):
        assert _json.loads(_json.dumps(value)) == meta[field] or field == "relabel"


@FUZZ
@given(
    name=st.sampled_from(["obs", "step", "flags", "row_episode", "ep_start", "ep_len", "ep_goal"]),
    rows=st.integers(0, 300),
    dtype=st.sampled_from(["<f4", "<f8", "<i8", "|u1", "|b1", "<i4"]),
)
def test_fuzz_buffer_arrays(
    tmp_path_factory: pytest.TempPathFactory, name: str, rows: int, dtype: str
) -> None:
    path = tmp_path_factory.mktemp("buf") / "buffer.npz"
    buf = _buffer()
    buf.save(path)
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    original = contents[name]
    contents[name] = np.zeros((rows, *original.shape[1:]), dtype)
    with open(path, "wb") as f:
        np.savez(f, **contents)
    same = contents[name].shape == original.shape and contents[name].dtype == original.dtype
    needle = "ep_" if name.startswith("ep_") else name
    ok = refused_or_accepted(lambda: _load_buffer(path), "buffer.npz", needle if not same else "")
    assert not ok or same


# ------------------------------------------------------------------ run folders (2, 4, 5, 7, 8)
def _cli(argv: list) -> None:  # type: ignore[type-arg]
    """``apps/train.py argv`` in-process; a refusal (exit status 2) becomes the ``ValueError``
    of its stderr message."""
    import contextlib
    import io

    import safenav_train

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            command = load_app("train").parse(argv)
            run = safenav_train.resume if argv[0] == "resume" else safenav_train.train
            run(command, print_fn=lambda _: None)
    except SystemExit as stop:
        raise ValueError(" ".join(err.getvalue().split())) from stop


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    import safenav_train

    out = tmp_path_factory.mktemp("runs")
    argv = [*_TINY_FLAGS, "--total-env-steps", "600", "--runs-dir", str(out)]
    return safenav_train.train(load_app("train").parse(argv), print_fn=lambda _: None).run_dir


def _copy(run_dir, tmp_path):  # type: ignore[no-untyped-def]
    import shutil

    dst = tmp_path / run_dir.name
    shutil.copytree(run_dir, dst, symlinks=True)
    return dst


def _latest(run):  # type: ignore[no-untyped-def]
    return (
        run
        / "checkpoints"
        / json.loads((run / "checkpoints" / "latest.json").read_text())["checkpoint"]
    )


def _rehash(folder) -> None:  # type: ignore[no-untyped-def]
    """Make the learner JSON's SHA-256 of the attachments agree again (a consistent forgery)."""
    import hashlib

    doc = json.loads((folder / "learner.json").read_text())
    for name in doc["attachments"]:
        doc["attachments"][name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    (folder / "learner.json").write_text(json.dumps(doc))


def _resume(run, **kw):  # type: ignore[no-untyped-def]
    import safenav_train

    cmd = safenav_train.Resume(str(run), progress_bar=False, **kw)
    return safenav_train.resume(cmd, print_fn=lambda _: None)


def _eval(run, **kw):  # type: ignore[no-untyped-def]
    import safenav_train

    opts = safenav_train.EvalOptions(path=str(run), **{"plots": 0, "max_tasks": 1, **kw})
    return safenav_train.evaluate_run(opts, print_fn=lambda _: None)


def _edit_json(path, change) -> None:  # type: ignore[no-untyped-def]
    doc = json.loads(path.read_text())
    doc = change(doc)
    path.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)


def _edit_app(run, change) -> None:  # type: ignore[no-untyped-def]
    """Replace the app's record in ``run/config.json`` by ``change(record)`` (a string: raw
    JSON text)."""
    doc = json.loads((run / "config.json").read_text())
    new = change(doc["app"])
    doc["app"] = "<raw>" if isinstance(new, str) else new
    text = json.dumps(doc)
    (run / "config.json").write_text(text.replace('"<raw>"', new) if isinstance(new, str) else text)


def test_app_record_env_cannot_import_modules(run_folder, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    for env in ("this:X", "SafeNav/Nope-v0", "CartPole-v1", ["SafeNav/SweepGoal-v0"], None):
        run = _copy(run_folder, tmp_path / f"e{abs(hash(str(env)))}")
        _edit_app(run, lambda d, env=env: {**d, "env": env})
        refused(lambda run=run: _eval(run), "config.json", "field 'app'", "field 'env'")
        refused(lambda run=run: _resume(run, total_env_steps=800), "config.json", "field 'env'")
    assert "Beautiful is better" not in capsys.readouterr().out  # nothing imported from it


def test_latest_json_outside_the_run_folder_is_refused(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import shutil

    outside = tmp_path / "elsewhere"
    shutil.copytree(_latest(run_folder), outside / "step_0000000600")
    pointers = [
        {"checkpoint": "../../elsewhere/step_0000000600", "env_steps": 600},
        {"checkpoint": str(outside / "step_0000000600"), "env_steps": 600},
        {"checkpoint": "step_0000000600", "env_steps": -1},
        {"checkpoint": 5},
        [],
        "[" * 10_000 + "]" * 10_000,
    ]
    for k, pointer in enumerate(pointers):
        run = _copy(run_folder, tmp_path / f"p{k}")
        text = pointer if isinstance(pointer, str) else json.dumps(pointer)
        (run / "checkpoints" / "latest.json").write_text(text)
        refused(lambda run=run: _eval(run), "latest.json")
        refused(lambda run=run: _resume(run, total_env_steps=800), "latest.json")
    run = _copy(run_folder, tmp_path / "link")
    latest = _latest(run)
    shutil.rmtree(latest)
    latest.symlink_to(outside / "step_0000000600", target_is_directory=True)
    refused(lambda: _eval(run), "outside")
    refused(lambda: _resume(run, total_env_steps=800), "outside")


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda d: {**d, "env_steps": -400}, "env_steps"),
        (lambda d: {k: v for k, v in d.items() if k != "updates"}, "updates"),
        (lambda d: {**d, "episodes": 10**400}, "episodes"),
        (lambda d: {**d, "window": []}, "window"),
        (lambda d: {**d, "logs": {"progress": 3}}, "logs"),
        (lambda d: {**d, "last_eval": {"eval/success_rate": "x"}}, "last_eval"),
        (lambda d: {**d, "window_episodes": [[1, 2]]}, "window_episodes"),
        (lambda d: {**d, "action_rng": []}, "action_rng"),
        (lambda d: {**d, "action_rng": {"state": {"state": "x"}}}, "action_rng"),
        (lambda d: {**d, "warm_action": [[1.0]]}, "warm_action"),
        (
            lambda d: {
                **d,
                "sample_rng": {**d["sample_rng"], "state": {"state": 10**400, "inc": 1}},
            },
            "sample_rng",
        ),
        (lambda d: {**d, "env_id": "SafeNav/PointGoal-v0"}, "env_id"),
        (lambda d: {**d, "algo": "sac"}, "algo"),
        (lambda d: [], "trainer.json"),
        (lambda d: "[" * 5000 + "]" * 5000, "nested"),
    ],
)
def test_hostile_trainer_json_is_refused(run_folder, tmp_path, change, needle: str) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    folder = _latest(run)
    _edit_json(folder / "trainer.json", change)
    refused(lambda: _resume(run, total_env_steps=800), "SHA-256")  # the checkpoint's hash
    _rehash(folder)
    refused(lambda: _resume(run, total_env_steps=800), needle)


@pytest.mark.parametrize(
    ("which", "change", "needle"),
    [
        ("learner.json", lambda d: "[" * 5000 + "]" * 5000, "nested"),
        ("learner.json", lambda d: [], "learner"),
        ("learner.json", lambda d: {**d, "meta": {**d["meta"], "lagrange": 3}}, "learner"),
        ("learner.json", lambda d: {**d, "meta": {**d["meta"], "param_groups": []}}, "learner"),
        ("learner.json", lambda d: {**d, "meta": {**d["meta"], "updates": "x"}}, "learner"),
        ("app", lambda d: "[" * 5000 + "]" * 5000, "nested"),
        ("app", lambda d: {**d, "num_envs": 10**30}, "num_envs"),
        ("app", lambda d: {**d, "algo": "ppo"}, "algo"),
        ("config.json", lambda d: {**d, "learner": []}, "learner"),
        ("config.json", lambda d: {**d, "learner": {"x": 1}}, "learner"),
        ("config.json", lambda d: {**d, "algo": "ppo"}, "learner"),
        (
            "config.json",
            lambda d: {**d, "learner": {**d["learner"], "hidden_sizes": [2**40]}},
            "cannot build|hidden|differs",
        ),
        (
            "config.json",
            lambda d: {**d, "trainer": {**d["trainer"], "total_env_steps": [1]}},
            "config.json",
        ),
        (
            "config.json",
            lambda d: {**d, "trainer": {**d["trainer"], "seed": 10**400}},
            "config.json",
        ),
        ("config.json", lambda d: {}, "config.json"),
    ],
)
def test_hostile_run_files_are_refused(
    run_folder, tmp_path, which: str, change, needle: str
) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    if which == "app":  # the app's record in config.json
        _edit_app(run, change)
    else:
        _edit_json((_latest(run) / which) if which == "learner.json" else (run / which), change)
    refused(lambda: _resume(run, total_env_steps=800), needle)
    refused(lambda: _eval(run), needle if which == "app" else "learner|config.json")


# ------------------------------------------------------------------ 3/4. the checkpoint's buffer
def test_buffer_is_covered_by_the_checkpoint_hash(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    folder = _latest(run)
    buf = _load_buffer(folder / "buffer.npz", compute_reward=print, compute_terminated=print)
    buf._obs[0, 0] += 1.0  # one changed number, still a valid buffer file
    buf.save(folder / "buffer.npz")
    refused(lambda: _resume(run, total_env_steps=800), "buffer.npz", "SHA-256")


def _foreign_buffer(capacity: int, obs_dim: int, steps: int):  # type: ignore[no-untyped-def]
    from goal_her import HerReplayBuffer, RelabelFractions

    return HerReplayBuffer(
        capacity, obs_dim, 2, max_episode_steps=steps, relabel=RelabelFractions(1, 0, 0)
    )


@pytest.mark.parametrize(
    ("field", "make"),
    [
        ("obs_dim", lambda c, d, t: _foreign_buffer(c, 24, t)),
        ("capacity", lambda c, d, t: _foreign_buffer(c // 2, d, t)),
        ("max_episode_steps", lambda c, d, t: _foreign_buffer(c, d, t + 1)),
    ],
)
def test_resume_refuses_a_foreign_buffer(run_folder, tmp_path, field: str, make) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    folder = _latest(run)
    own = _load_buffer(folder / "buffer.npz", compute_reward=print, compute_terminated=print)
    make(own.capacity, own.obs_dim, own.max_episode_steps).save(folder / "buffer.npz")
    _rehash(folder)
    refused(lambda: _resume(run, total_env_steps=800), "buffer.npz", field)


# ------------------------------------------------------------------ 10. the CLI
_TINY_FLAGS = [
    "speis", "--env", "SafeNav/SweepGoal-v0", "--learning-starts", "200", "--num-envs", "2",
    "--learner.hidden-sizes", "16", "16", "--learner.subgoal.hidden-sizes", "16", "16",
    "--learner.batch-size", "16", "--learner.prior-samples", "2", "--eval-interval", "200",
    "--eval-max-tasks", "2", "--checkpoint-interval", "200", "--no-progress-bar",
]  # fmt: skip


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--torch-threads", "0"], "--torch-threads"),
        (["--plot-task", "999"], "--plot-task"),
        (["--eval-max-tasks", "0"], "--eval-max-tasks"),
        (["--learning-starts", "-1"], "learning.starts"),
        (["--eval-interval", "-1"], "eval.interval"),
        (["--checkpoint-interval", "-1"], "checkpoint.interval"),
        (["--updates-per-step", "-1"], "updates.per.step"),
        (["--warmup-action-hold", "0"], "warmup.action.hold"),
        (["--collision-cost", "-1"], "collision.cost"),
        (["--num-envs", "0"], "--num-envs"),
        (["--seed", "-1"], "seed"),
        (["--total-env-steps", "0"], "total.env.steps"),
        (["--learner.batch-size", "0"], "batch.size"),
        (["--learner.hidden-sizes", "0"], "hidden.sizes"),
        (["--learner.alpha", "nan"], "alpha"),
        (["--learner.n-step", "0"], "n_step"),
        (["--learner.batch-size", "600000"], "--learner.batch-size"),
        (["--learner.hidden-sizes", "100000"], "--learner.hidden-sizes"),
        (["--learner.prior-samples", "100000"], "--learner.prior-samples"),
        (["--learner.subgoal.components", "5000"], "--learner.subgoal.components"),
        (["--demo-speed", "nan"], "--demo-speed"),
        (["--env", "SafeNav/Nope-v0"], "--env"),
    ],
)
def test_bad_train_options_fail_before_any_folder_or_training(
    tmp_path, flags: list, needle: str
) -> None:  # type: ignore[no-untyped-def]
    import time

    out = tmp_path / "runs"
    argv = [*_TINY_FLAGS, "--total-env-steps", "600", "--runs-dir", str(out), *flags]
    t0 = time.perf_counter()
    refused(lambda: _cli(argv), needle, flags[-1] if flags[-1] != "nan" else "nan")
    assert not out.exists() or not any(out.iterdir()), "a run folder was left behind"
    assert time.perf_counter() - t0 < 20  # refused before training (600 steps take longer)


def test_out_under_a_regular_file_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import safenav_train

    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (blocker, blocker / "runs"):
        argv = [*_TINY_FLAGS, "--runs-dir", str(out)]
        refused(lambda argv=argv: _cli(argv), "--runs-dir", "regular file")
        opts = safenav_train.EvalOptions(path=str(tmp_path), out=str(out))
        refused(lambda opts=opts: safenav_train.evaluate_run(opts), "--out")


def test_bad_eval_options_are_refused(run_folder) -> None:  # type: ignore[no-untyped-def]
    for kw, needle in (
        ({"max_tasks": -1}, "--max-tasks"),
        ({"max_tasks": 0}, "--max-tasks"),
        ({"plots": -1}, "--plots"),
        ({"subgoals": -2}, "--subgoals"),
    ):
        refused(lambda kw=kw: _eval(run_folder, **kw), needle)


def test_the_cli_prints_one_error_line_without_a_traceback(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import subprocess
    import sys

    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = subprocess.run(
        [
            sys.executable,
            str(APPS / "train.py"),
            "--runs-dir",
            str(blocker / "runs"),
            "--torch-threads",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    refused(
        lambda: (_ for _ in ()).throw(ValueError(proc.stderr)), "^error: --runs-dir .* regular file"
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------ 5. kills, resume, TensorBoard
def _scalars(run, tag: str) -> list[int]:  # type: ignore[no-untyped-def]
    from safe_sac.runlog import event_files, read_scalars

    return [step for t, step, _, _ in read_scalars(event_files(run / "tensorboard")) if t == tag]


def _eval_steps(run) -> list[int]:  # type: ignore[no-untyped-def]
    import csv

    with (run / "eval.csv").open() as f:
        return [int(r["global_step"]) for r in csv.DictReader(f)]


def _start_training(out, total: int):  # type: ignore[no-untyped-def]
    import subprocess
    import sys

    flags = [*_TINY_FLAGS, "--total-env-steps", str(total), "--runs-dir", str(out)]
    return subprocess.Popen(
        [sys.executable, str(APPS / "train.py"), *flags],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_checkpoint(out, proc, steps: int):  # type: ignore[no-untyped-def]
    import time

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        pointers = list(out.glob("*/checkpoints/latest.json"))
        if pointers:
            try:
                if json.loads(pointers[0].read_text())["env_steps"] >= steps:
                    return pointers[0].parents[1]
            except (ValueError, KeyError):
                pass  # being replaced
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint at {steps} steps (exit {proc.poll()})")


def test_killed_run_resumes_with_every_evaluation_once(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """SIGKILL after the checkpoint at 400 steps, resume: eval.csv equals the uninterrupted
    run's (the module's run folder, same seed), and TensorBoard holds every evaluation once."""
    import signal

    out = tmp_path / "runs"
    proc = _start_training(out, 600)
    run = _wait_for_checkpoint(out, proc, 400)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    COUNTS_before = _eval_steps(run)
    _resume(run)
    assert _eval_steps(run) == _eval_steps(run_folder) and len(COUNTS_before) >= 2
    assert (run / "eval.csv").read_text() == (run_folder / "eval.csv").read_text()
    for tag in ("eval/success_rate", "eval/collision_rate"):
        assert _scalars(run, tag) == _eval_steps(run) == _scalars(run_folder, tag)
    accepted(lambda: None)


def test_resume_of_a_resumed_run_keeps_every_point_once(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    _resume(run, total_env_steps=800)
    _resume(run, total_env_steps=1000)
    steps = _eval_steps(run)
    assert steps == sorted(set(steps)) and steps[-1] >= 1000
    assert _scalars(run, "eval/success_rate") == steps


# ------------------------------------------------------------------ 9. Ctrl-C
def test_first_ctrl_c_checkpoints_and_prints_the_resume_command(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import shlex
    import signal

    out = tmp_path / "runs"
    proc = _start_training(out, 600)
    run = _wait_for_checkpoint(out, proc, 200)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert proc.returncode == 130, stderr
    assert len(lines) == 1 and lines[0].startswith("interrupted at env step"), stderr
    stopped = int(lines[0].split("env step ")[1].split()[0])
    assert json.loads((run / "checkpoints" / "latest.json").read_text())["env_steps"] == stopped
    command = shlex.split(lines[0].split("resume with: ")[1])
    assert command[:4] == ["uv", "run", "apps/train.py", "resume"] and command[4] == str(run)
    import safenav_train

    resume = load_app("train").parse([*command[3:], "--no-progress-bar"])
    outcome = safenav_train.resume(resume, print_fn=lambda _: None)
    steps = _eval_steps(outcome.run_dir)
    assert steps == sorted(set(steps)) and steps[-1] >= 600
    assert _scalars(run, "eval/success_rate") == steps
    accepted(lambda: None)


def test_second_ctrl_c_stops_at_once() -> None:
    import signal

    from safe_sac.trainer import _StopOnInterrupt

    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under a shell's background job
    with _StopOnInterrupt() as stop:
        signal.raise_signal(signal.SIGINT)
        assert stop.requested  # the first: only noted
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before  # the handler is put back


def test_resume_refuses_a_buffer_of_another_env_with_the_same_shapes(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    folder = _latest(run)
    own = _load_buffer(folder / "buffer.npz", compute_reward=print, compute_terminated=print)
    own.save(folder / "buffer.npz", label="env SafeNav/SweepGoalOther-v0, algo speis")
    _rehash(folder)
    refused(lambda: _resume(run, total_env_steps=800), "buffer.npz", "label")


def test_resume_refuses_options_it_would_ignore(run_folder) -> None:  # type: ignore[no-untyped-def]
    """``train.py resume`` has only the options a resumed run can change: the rest come from
    the run folder, and naming one is an error that names it."""
    for flags in (
        ["--env", "SafeNav/PointGoal-v0"],
        ["--seed", "3"],
        ["--runs-dir", "elsewhere"],
        ["--learner.batch-size", "7", "--num-envs", "1"],
        ["--demo-episodes", "3"],
    ):
        argv = ["resume", str(run_folder), *flags]
        refused(lambda argv=argv: _cli(argv), flags[0], "unrecognized|unknown")


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (
            lambda run: (run / "eval.csv").write_bytes(
                b"global_step,x\\n" + b"1," + b"a" * 200_000 + b"\\n"
            ),
            "eval.csv",
        ),
        (lambda run: (run / "progress.csv").write_bytes(b"\\x00\\xff" * 100), "progress.csv"),
        (
            lambda run: next((run / "tensorboard").iterdir()).write_bytes(
                b"\\x00" * 12 + b"\\xff" * 40
            ),
            "event file",
        ),
    ],
)
def test_hostile_logs_are_refused(run_folder, tmp_path, change, needle: str) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    change(run)
    refused(lambda: _resume(run, total_env_steps=800), needle)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (
            lambda d: {
                **d,
                "meta": {
                    **d["meta"],
                    "config": {**d["meta"]["config"], "hidden_sizes": [2**40, 2**40]},
                },
            },
            "cannot build|hidden|config differs",
        ),
        (
            lambda d: {
                **d,
                "meta": {
                    **d["meta"],
                    "param_groups": {
                        k: [{**g, "lr": "x"} for g in v]
                        for k, v in d["meta"]["param_groups"].items()
                    },
                },
            },
            "lr",
        ),
        (
            lambda d: {
                **d,
                "meta": {
                    **d["meta"],
                    "param_groups": {
                        k: [{**g, "evil": 1} for g in v]
                        for k, v in d["meta"]["param_groups"].items()
                    },
                },
            },
            "evil",
        ),
    ],
)
def test_hostile_learner_meta_is_refused(run_folder, tmp_path, change, needle: str) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    _edit_json(_latest(run) / "learner.json", change)
    refused(lambda: _eval(run), needle)
    refused(lambda: _resume(run, total_env_steps=800), needle)


def test_non_finite_weights_are_refused(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import hashlib

    from safetensors.torch import load_file, save_file

    run = _copy(run_folder, tmp_path)
    folder = _latest(run)
    tensors = load_file(str(folder / "learner.safetensors"))
    name = next(k for k, v in tensors.items() if v.is_floating_point() and v.numel() > 1)
    tensors[name].view(-1)[0] = float("nan")
    save_file(tensors, str(folder / "learner.safetensors"))
    _edit_json(
        folder / "learner.json",
        lambda d: {
            **d,
            "sha256": hashlib.sha256((folder / "learner.safetensors").read_bytes()).hexdigest(),
        },
    )
    refused(lambda: _eval(run), "NaN", name)


def test_an_event_file_cut_short_by_a_kill_is_kept(run_folder, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run = _copy(run_folder, tmp_path)
    event = next((run / "tensorboard").iterdir())
    event.write_bytes(event.read_bytes()[:-7])  # the last record (the 601 points) cut short
    accepted(lambda: _resume(run, total_env_steps=800))
    assert _scalars(run, "eval/success_rate") == _eval_steps(run)


@FUZZ
@given(
    which=st.sampled_from(["trainer.json", "config.json", "latest.json", "learner.json"]),
    path=st.lists(st.integers(0, 50), min_size=1, max_size=3),
    value=_json_values(),
)
def test_fuzz_run_folder_files(
    run_folder, tmp_path_factory, which: str, path: list, value: object
) -> None:  # type: ignore[no-untyped-def]
    """Each run-folder loader on its file with one value replaced: accepted, or a ValueError
    that names the file."""
    import safenav_train
    from safe_sac.runfolder import check_trainer_state, latest_checkpoint

    folder = _latest(run_folder)
    files = {
        "trainer.json": folder / "trainer.json",
        "config.json": run_folder / "config.json",
        "latest.json": run_folder / "checkpoints" / "latest.json",
        "learner.json": folder / "learner.json",
    }
    doc = _mutate(json.loads(files[which].read_text()), path, value)
    if which == "trainer.json":
        refused_or_accepted(lambda: check_trainer_state(doc, "'trainer.json'"), "trainer.json")
        return
    import shutil

    dst = tmp_path_factory.mktemp("fz") / run_folder.name
    shutil.copytree(run_folder, dst)
    target = dst / files[which].relative_to(run_folder)
    target.write_text(json.dumps(doc))
    loaders = {
        "config.json": lambda: safenav_train.read_run_meta(dst),
        "latest.json": lambda: latest_checkpoint(dst / "checkpoints"),
        "learner.json": lambda: safenav_train.load_learner(_latest(dst) / "learner"),
    }
    refused_or_accepted(loaders[which], which)
