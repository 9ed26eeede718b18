"""Shared, session-scoped fixtures: every compiled program the suite needs more than once.

The machine this runs on has two CPU cores, so the suite keeps everything tiny and builds
each scene, policy and trainer once per pytest worker (`make test` runs two, a file each).
XLA programs also go to jax's persistent compilation cache (outside the repository), so a
second run of the suite skips most compiles.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import pathlib

# Most of the suite's time is XLA compiling programs that then run a few tiny steps, so the
# suite compiles with most of XLA's optimizations off (cold cache, 2 cores: 1,181 s against
# 4,039 s; the semantics are the same). Set before jax is imported so the CLI subprocesses the tests start
# inherit it; JAX_DISABLE_MOST_OPTIMIZATIONS=0 compiles as training does.
os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")
# Two of XLA:CPU's code generation choices roughly halve what is left of a compile: the older
# fusion emitters, and the module emitted as one piece instead of split for parallel codegen
# (2 cores, shared by two pytest workers). The ant_push step compiled in 3.5 to 4.4 s against
# 7.6 to 10.8 s; test_sac, test_td3, test_checkpoint and test_cheetah_pusher took 117 s against
# 209 s, cold cache, one process; the whole suite 1,313 s against 1,929 s (fresh machine, two
# workers). Both are XLA's own supported paths: the ant_push step's output came out bit-identical
# and every test passes unchanged.
# Appended, so flags a caller sets come first and a caller's own choice of these two wins.
SUITE_XLA_FLAGS = ("--xla_cpu_use_fusion_emitters=false", "--xla_cpu_parallel_codegen_split_count=1")
_caller_flags = os.environ.get("XLA_FLAGS", "")
os.environ["XLA_FLAGS"] = " ".join([_caller_flags] + [
    flag for flag in SUITE_XLA_FLAGS if flag.split("=")[0] not in _caller_flags]).strip()

import jax  # noqa: E402

if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    jax.config.update("jax_compilation_cache_dir", str(pathlib.Path.home() / ".cache" / "composer" / "jax"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)

import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

from composer import config as C  # noqa: E402
from composer import skills as skill_files  # noqa: E402
from composer.policies import composite_policy  # noqa: E402
from composer.types import Transition  # noqa: E402
from envs_mjx import registry  # noqa: E402

SKILL_NAMES = ("up", "down", "left", "right")


@pytest.fixture(autouse=True)
def _xla_optimizations(request):
    """A test marked ``optimized`` compiles with XLA's optimizations on: its time is training, not
    compiling (the learning tests ran 1.4x faster so), and the suite keeps a path compiled as
    training compiles it. Programs compiled before are not recompiled; these tests build their own."""
    if request.node.get_closest_marker("optimized") is None:
        yield
        return
    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", False)
    try:
        yield
    finally:
        jax.config.update("jax_disable_most_optimizations", before)


@pytest.fixture
def jax_cache_settings():
    """jax's persistent-cache settings, as they were before the test, put back after it (a
    test of the sittings' cache setup changes them process-wide)."""
    import jax

    before = (jax.config.jax_compilation_cache_dir, jax.config.jax_persistent_cache_min_compile_time_secs)
    yield jax.config
    jax.config.update("jax_compilation_cache_dir", before[0])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", before[1])


def types_of(tree):
    """A state's structure and each leaf's (shape, dtype, weak type): a jitted loop whose step
    returns the types it takes never recompiles. The structure compares MJX's static arrays by
    content (as jax does); a dataclass's own == would compare them as arrays and refuse."""
    leaves, structure = jax.tree.flatten(tree)
    return structure, [(x.shape, x.dtype, getattr(x, "weak_type", False)) for x in leaves]


def run_log(run_dir: pathlib.Path) -> list[dict]:
    """A run folder's log.jsonl: a record per epoch."""
    import json

    return [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]


def train_quietly(config: C.Config, runs_dir: pathlib.Path, name: str) -> tuple[dict, list[dict]]:
    """runner.run of ``config`` into ``runs_dir/name`` without output: (the summary's final
    figures, the run's log)."""
    from composer import runner

    config = dataclasses.replace(config, runs_dir=str(runs_dir), run_name=name)
    summary = runner.run(C.validate(config), progress=False, log=lambda line: None)
    return summary["final"], run_log(runs_dir / name)


# Small composite networks: the shapes of the paper's model at a fraction of its cost.
TINY_COMPOSITE = C.CompositeConfig(lstm_units=8, attention_units=8, decoder_layers=(16,))

# The smallest trainer that still exercises everything: 2 seeds, 4 envs, 4 vector steps
# per epoch, 10-step episodes. Shared by the checkpoint and runner tests so their
# programs compile once (the persistent cache serves the second build).
TINY_FLAT = C.Config(
    env="pointmass",
    policy="flat",
    sac=C.SACConfig(batch_size=16, hidden=(16, 16)),
    train=C.TrainConfig(num_envs=4, epochs=2, steps_per_epoch=16, updates_per_step=1, buffer_size=256,
                        warmup_steps=16, eval_episodes=4, seeds=2, episode_length=10),
)


# The one-step problem the learners' tests learn (SAC's and TD3's): reward -|a - 0.5|^2 summed
# over the action, no bootstrap (discount 0).
TOY_OBS, TOY_ACT, TOY_BATCH, TOY_OBS_SCALE, TOY_TARGET = 3, 2, 64, 0.3, 0.5


def toy_batch(key) -> Transition:
    ko, ka, kn = jax.random.split(key, 3)
    obs = TOY_OBS_SCALE * jax.random.normal(ko, (TOY_BATCH, TOY_OBS))
    action = jax.random.uniform(ka, (TOY_BATCH, TOY_ACT), minval=-1.0, maxval=1.0)
    reward = -jnp.sum((action - TOY_TARGET) ** 2, axis=-1)
    return Transition(obs, action, reward, jnp.zeros(TOY_BATCH), jax.random.normal(kn, (TOY_BATCH, TOY_OBS)))


def train_on_toy(learner, updates: int, seeds: int = 2):
    """``updates`` jitted updates of ``learner`` on fresh toy batches, vmapped over ``seeds``:
    (states, per-update metrics, deterministic actions on 32 observations), on the host."""

    def train(key):
        k_init, k_run, k_eval = jax.random.split(key, 3)

        def one(state, k):
            kb, ku = jax.random.split(k)
            return learner.update(state, toy_batch(kb), jax.random.split(ku, TOY_BATCH))

        state, metrics = jax.lax.scan(one, learner.init(k_init), jax.random.split(k_run, updates))
        action, _ = learner.act_deterministic(state, TOY_OBS_SCALE * jax.random.normal(k_eval, (32, TOY_OBS)))
        return state, metrics, action

    return jax.device_get(jax.jit(jax.vmap(train))(jax.random.split(jax.random.key(0), seeds)))


@pytest.fixture(scope="session")
def pointmass():
    return registry.make("pointmass")


@pytest.fixture(scope="session")
def pm_reset(pointmass):
    return jax.jit(pointmass.reset)


@pytest.fixture(scope="session")
def pm_step(pointmass):
    return jax.jit(pointmass.step)


@pytest.fixture(scope="session")
def pm_physics_init(pointmass):
    return jax.jit(pointmass.physics_init)


@pytest.fixture(scope="session")
def skill_set():
    return skill_files.load_set("pointmass", SKILL_NAMES)


class SkillTask:
    """A skill task with its shipped skill and a jitted deterministic rollout (tanh of the mean)."""

    def __init__(self, name: str, steps: int = 10):
        self.name = name
        self.env = registry.make_skill_task("pointmass", name)
        self.skill = skill_files.load("pointmass", name)
        self.steps = steps
        env, module = self.env, self.skill.module

        def rollout(skill_params, key):
            state = env.reset(key)

            def step(state, _):
                mean, _ = module.apply(skill_params, state.obs)
                action = jnp.tanh(mean)
                nxt = env.step(state, action)
                return nxt, {"obs": state.obs, "action": action, "next_obs": nxt.obs, "reward": nxt.reward,
                             "done": nxt.done, "qvel": nxt.pipeline_state.qvel, "metrics": nxt.metrics}

            return jax.lax.scan(step, state, None, length=steps)

        self._rollout = jax.jit(rollout)

    @functools.cache
    def rollout(self, seed: int = 0):
        """(final state, trajectory) of the shipped skill from the reset of ``seed``, on the host."""
        return jax.device_get(self._rollout(self.skill.params, jax.random.key(seed)))


@pytest.fixture(scope="session")
def skill_tasks():
    return functools.lru_cache(maxsize=None)(SkillTask)


@pytest.fixture(scope="session")
def composite_factory(skill_set):
    """``factory(architecture, variant, skills=None) -> Policy`` over the shipped skills, tiny networks."""

    @functools.lru_cache(maxsize=None)
    def make(architecture: str, variant: str, names: tuple = SKILL_NAMES):
        skills = skill_set if names == SKILL_NAMES else skill_files.load_set("pointmass", names)
        cfg = dataclasses.replace(TINY_COMPOSITE, architecture=architecture, variant=variant)
        return composite_policy(skills, 4, cfg), skills

    return make


class TinyTrainer:
    """runner.build of TINY_FLAT with the same jitted, seed-vmapped programs runner.run uses."""

    def __init__(self, config: C.Config):
        from composer import runner

        self.config = config
        self.env, _, self.learner, self.trainer = runner.build(config)
        self.init = jax.jit(jax.vmap(self.trainer.init))
        self.epoch = jax.jit(jax.vmap(self.trainer.epoch))
        self.keys = jax.random.split(jax.random.key(config.train.seed), config.train.seeds)


@pytest.fixture(scope="session")
def tiny_trainer():
    return TinyTrainer(TINY_FLAT)


class JittedScene:
    """A scene with its reset and step jitted once, and helpers to set physics states.

    States are set by editing ``qpos``/``qvel``/``xfrc_applied`` of a reset state, since
    ``mjx.step`` recomputes everything else from them.
    """

    def __init__(self, env):
        self.env = env
        self.reset = jax.jit(env.reset)
        self.step = jax.jit(env.step)

    def set(self, state, qpos=None, qvel=None, **fields):
        data = state.pipeline_state
        if qpos is not None:
            data = data.replace(qpos=jnp.asarray(qpos, jnp.float32))
        if qvel is not None:
            data = data.replace(qvel=jnp.asarray(qvel, jnp.float32))
        return state.replace(pipeline_state=data.replace(**fields))

    def push(self, state, body: str, force, seconds: float):
        """Applies a constant world-frame force to ``body`` for ``seconds`` of zero-action steps
        (in seconds, since the ant variants' control steps differ in length)."""
        import numpy as np

        steps = max(1, round(seconds / self.env.dt))
        xfrc = np.zeros((self.env.mj_model.nbody, 6), np.float32)
        xfrc[self.env.mj_model.body(body).id, :3] = force
        state = self.set(state, xfrc_applied=jnp.asarray(xfrc))
        for _ in range(steps):
            state = self.step(state, jnp.zeros(self.env.action_size))
        return state


@pytest.fixture(scope="session")
def scene():
    """``scene(task)`` or ``scene(family, skill)``: a JittedScene, built once per session."""

    @functools.lru_cache(maxsize=None)
    def make(name: str, skill: str | None = None) -> JittedScene:
        return JittedScene(registry.make_skill_task(name, skill) if skill else registry.make(name))

    return make


# The longest files first (cold cache, 2 cores), so that the two workers end together instead
# of one finishing a long file alone; the rest keep their order.
LONGEST_FIRST = ("test_end_to_end.py", "test_end_to_end_hiro.py", "test_ant.py", "test_runner.py",
                 "test_cheetah_pusher.py", "test_skill_cache.py", "test_policies.py", "test_render.py",
                 "test_brax_wrappers.py", "test_table1.py")


def pytest_collection_modifyitems(session, config, items):
    """The longest files first (LONGEST_FIRST). The 4-device data-parallel tests run in a child
    process (tests/test_data_parallel.py): start it now and wait for it last, so that it runs
    beside the rest of the suite."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
    waiting = [item for item in items if item.name == "test_on_four_cpu_devices"]
    if waiting and jax.device_count() < 4:
        items[:] = [item for item in items if item not in waiting] + waiting
        waiting[0].module.start_four_device_run()


@pytest.fixture(scope="module", autouse=True)
def release_compiled_programs():
    """Drops jax's compiled programs after each test file (runner.release_compiled_programs):
    kept for the whole suite, their memory mappings outgrew vm.max_map_count (test_ant,
    test_scenes and test_hiro alone reached 21-23k), and late in the suite XLA then aborted or
    segfaulted in whatever test was compiling."""
    yield
    from composer import runner

    runner.release_compiled_programs()
