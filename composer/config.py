"""Typed configs with the paper's defaults, and their command-line overrides.

Overrides are ``section.field=value`` words (``sac.learning_rate=1e-3``,
``train.seeds=5``, ``composite.architecture=no_brnn``); a bare ``field=value`` addresses
the top level. Every value is checked before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import typing
from dataclasses import dataclass, field
from typing import Optional

ARCHITECTURES = ("attention", "no_attention", "no_brnn", "no_attention_no_brnn")
# Architectures whose output is a set of mixture weights over the skills.
WEIGHTED_ARCHITECTURES = ("attention", "no_brnn")
VARIANTS = ("paper", "released")
POLICIES = ("composite", "flat")
SKILL_CACHE = ("auto", "on", "off")
LEARNERS = ("sac", "td3", "hiro")
TD3_LOSSES = ("huber", "squared")
GOAL_SPACES = ("xy", "full")


class ConfigError(ValueError):
    """A config value or override that cannot be used; the message names the accepted values."""


@dataclass(frozen=True)
class SACConfig:
    """SAC (Haarnoja et al.) with the paper's Table 3 values."""

    learning_rate: float = 3e-4
    discount: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    reward_scale: float = 1.0
    hidden: tuple[int, ...] = (256, 256)
    learn_alpha: bool = True
    init_alpha: float = 1.0
    target_entropy: Optional[float] = None  # None: minus the action size
    # The paper's Appendix A.1 variant: a separate V network with a target, Q bootstraps from V'.
    value_network: bool = False
    # Steps for which one draw of the composite's gumbel weight noise is held while collecting
    # (per env, drawn afresh at each episode's start). 1: a fresh draw every step, the paper.
    # At the ant's 0.02 s steps a fresh draw each step mixes the skills into a jitter that
    # carried the ant 1.4 m in 20 s (untrained scores, results/oracle_weights.md); held for
    # the episode, one skill carried it 25 m. The losses still draw fresh noise per sample.
    weight_noise_hold: int = 1


@dataclass(frozen=True)
class TD3Config:
    """TD3 (Fujimoto et al. 2018) with HIRO's reference code's values at both of its levels
    (FACTS.md): 300-300 actor and twin critics, Adam at 1e-4 (actor) and 1e-3 (critics),
    the actor and the targets updated every second step, a Huber TD loss. The paper's Table 3
    gives HIRO's minibatch as 128 (HIRO's code 100). Actions are in [-1, 1], and the noises are
    in those units: ``exploration_noise``, the std of the Gaussian added while collecting
    (TD3's paper: 0.1 of the range; HIRO's low level: 1 of its ant's ±30, i.e. 1/30), and
    ``target_noise`` clipped at ``target_noise_clip``, the target-policy smoothing (TD3's
    paper: 0.2 and 0.5 of the range). HIRO's code adds its 0.2 clipped at 0.5 in raw action
    units, 1/150 of its ant's range: the HIRO ant experiments set that fraction, and the high
    level's is ``HIROConfig.goal_target_noise``, in goal units."""

    actor_learning_rate: float = 1e-4
    critic_learning_rate: float = 1e-3
    discount: float = 0.99
    tau: float = 0.005
    batch_size: int = 128
    hidden: tuple[int, ...] = (300, 300)
    policy_delay: int = 2  # critic steps per actor and target step
    target_noise: float = 0.2
    target_noise_clip: float = 0.5
    exploration_noise: float = 0.1
    # "huber": the TD error's Huber loss with delta 1 (HIRO's code); "squared": 0.5 x its square (TD3's paper).
    loss: str = "huber"
    reward_scale: float = 1.0


@dataclass(frozen=True)
class HIROConfig:
    """HIRO (Nachum et al. 2018) with TD3 (``td3``) at both levels; the low level is
    ``Config.policy``: the composite over the frozen skills (the paper's Algorithm 2) or a
    flat policy (standard HIRO). Defaults: HIRO's reference code (FACTS.md)."""

    # The high level proposes a goal every this many seconds of the scene: HIRO's 10 steps
    # of 0.1 s. Set in seconds, like the episode limits, so the paper's ant (0.02 s per
    # action) decides every 50 steps and HIRO's low-torque ant every 10.
    high_level_seconds: float = 1.0
    # What a goal is, relative to where the agent is: "xy", its position in the plane (the
    # scene's path_xy), as HIRO's xy variant; "full", HIRO's paper's full state (the scene's
    # goal_state: for the ant, torso xyz, orientation and joint angles, within HIRO's limits).
    goal_space: str = "xy"
    goal_range: float = 10.0  # xy goals lie in [-range, range] per dimension (HIRO: ±10)
    goal_noise: float = 1.0  # std of the high level's exploration noise, in goal units (HIRO: 1)
    # The high level's target-policy smoothing, in goal units: HIRO's code adds N(0, 0.2²)
    # clipped at ±0.5 to its target actor's goal in raw units (its ddpg_agent's TD3Agent), as
    # the HIRO ant experiments set. None: ``td3``'s, as a fraction of the range (TD3's paper).
    goal_target_noise: Optional[float] = None
    goal_target_noise_clip: Optional[float] = None
    high_reward_scale: float = 0.1  # the high level learns from 0.1 x the env's rewards summed over its steps
    # Off-policy correction: relabel each replayed goal with the most likely of this many
    # candidates (the original, the achieved displacement, and draws around it); 1 turns it off.
    correction_candidates: int = 10
    # Score the candidates on one action per this many seconds of a segment (the first
    # included), not on every action. None: every action, as HIRO's reference does at its
    # 10 actions a second. The scoring is most of a HIRO update's arithmetic (the low level
    # run for every candidate at every step: 128 x 10 x 50 rows a high-level step on the
    # paper's ant); 0.1 scores the paper's ant (0.02 s a step) on every 5th action, HIRO's
    # 10 a second, and leaves the low-torque ant (0.1 s) as it is.
    correction_step_seconds: Optional[float] = None
    # Low-level gradient steps per high-level one. HIRO's reference trains the low level
    # every env step and the high level every 10 (train_uvf.num_collect_per_meta_update);
    # with the low level at about its rate per simulated second (the ant's 1 update per 4
    # steps of 0.02 s: 12.5 a second against its 10), 10 keeps the high level at its rate
    # too. 1: both levels at every step.
    high_update_period: int = 10
    # Not the paper's method: the composite low level's executed weights follow its own by an
    # exponential average with this time constant in seconds, w_t = (1 - a) w_(t-1) + a w*,
    # a = step / constant (``policies.smoothed_composite``; HIRO carries w_(t-1) and the low
    # level sees it). Per-step switching throws the ant; routed weights smoothed over ~1 s
    # reach Ant Maze's goal 0.81 of the time against 0.31 (results/oracle_weights.md).
    # None: the paper's weights, chosen afresh every step.
    weight_time_constant: Optional[float] = None


@dataclass(frozen=True)
class CompositeConfig:
    """The composition model (paper Table 4: BiLSTM 128, decoder 128, attention 128, T = 0.5)."""

    architecture: str = "attention"
    # "paper": gumbel-softmax weights, action tanh(sum_i w_i u_i) with an exact density given w.
    # "released": plain softmax, action sum_i w_i a_i, mixture log-density (authors' code).
    variant: str = "paper"
    temperature: float = 0.5
    lstm_units: int = 128
    decoder_layers: tuple[int, ...] = (128,)
    attention_units: int = 128


@dataclass(frozen=True)
class TrainConfig:
    num_envs: int = 16
    epochs: int = 20
    steps_per_epoch: int = 1000  # env steps per epoch, summed over the parallel envs
    updates_per_step: int = 1  # gradient updates per vectorised env step
    buffer_size: int = 1_000_000
    warmup_steps: int = 10_000  # uniform random actions before learning, summed over envs
    eval_episodes: int = 100
    seeds: int = 3  # trials trained side by side in one vmapped program
    seed: int = 0
    episode_length: Optional[int] = None  # None: the scene's own
    checkpoint_every: int = 1  # epochs between checkpoints (the last epoch is always saved)
    # The composite's frozen skill outputs (means and log-stds at s and at s') kept in the
    # replay at insert time, so that no update runs the skills: "on", "off", or "auto", which
    # a run resolves when it starts (and records): on where the skills then run on fewer rows
    # per env step (num_envs at insert) than the updates would run them on (2 x batch x
    # updates_per_step). The replay grows by 4 x skills x action size floats per transition.
    cache_skill_outputs: str = "auto"
    # Devices (GPUs) of this host to split the envs, replay and batches over (data
    # parallel); num_envs, sac.batch_size and eval_episodes must divide evenly. Results
    # match a one-device run of the same config up to float rounding.
    devices: int = 1


@dataclass(frozen=True)
class SceneConfig:
    """Parameters of the task itself (``envs_mjx.registry.scene_params``); None keeps the
    scene's own. Every method of a comparison trains on the same task."""

    # Random Goal's and Cross Maze's distance term: "squared" (their default, the paper's
    # appendix, -0.3·d² per step) or "progress" (the authors' released code, 0.3·(d before a
    # step - d after it)).
    distance_reward: Optional[str] = None


def scene_params(config: "Config") -> dict:
    """The keywords of ``envs_mjx.registry.make`` that ``config.scene`` sets."""
    return {k: v for k, v in dataclasses.asdict(config.scene).items() if v is not None}


@dataclass(frozen=True)
class Config:
    env: str = "pointmass"
    # "sac"; "td3"; "hiro": two levels of TD3, ``policy`` the low level's
    learner: str = "sac"
    policy: str = "composite"
    skills: Optional[tuple[str, ...]] = None  # None: all of the scene's skills, in its order
    skill_dir: Optional[str] = None  # None: the skills shipped with the package
    sac: SACConfig = field(default_factory=SACConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    hiro: HIROConfig = field(default_factory=HIROConfig)
    composite: CompositeConfig = field(default_factory=CompositeConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    runs_dir: str = "runs"
    run_name: Optional[str] = None
    tensorboard: bool = True  # a TensorBoard log in the run folder, beside log.jsonl


# The env-step counter is an int32 on the device.
MAX_ENV_STEPS = 2**31 - 1
# train.seed and train.seed + EVAL_SEED_OFFSET must both be valid key seeds.
EVAL_SEED_OFFSET = 1_000_003
MAX_SEED = 2**31 - 1 - EVAL_SEED_OFFSET


def _fields(obj, prefix: str = ""):
    """(dotted name, value, type hint) of every leaf field of a config, sections expanded."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value, name = getattr(obj, f.name), prefix + f.name
        if dataclasses.is_dataclass(value):
            yield from _fields(value, name + ".")
        else:
            yield name, value, hints[f.name]


def _fits(value, hint) -> bool:
    """Whether ``value`` is of the field's type (an int passes for a float, a bool never for a number)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union and type(None) in args:
        return value is None or _fits(value, next(a for a in args if a is not type(None)))
    if origin is tuple:
        return isinstance(value, tuple) and all(_fits(v, args[0]) for v in value)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def _type_name(hint) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def validate(config: Config) -> Config:
    """Refuses values that cannot train; returns the config unchanged when all is well.

    Every field must have its declared type (a config.json edited by hand may not), every
    float must be finite, and every number must lie in its range.
    """
    for name, value, hint in _fields(config):
        if not _fits(value, hint):
            raise ConfigError(f"{name}={value!r}: expected a value of type {_type_name(hint)}")
        numbers = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in numbers):
            raise ConfigError(f"{name} must be a finite number, got {value}")
    t, s, c, d, h = config.train, config.sac, config.composite, config.td3, config.hiro
    if config.learner not in LEARNERS:
        raise ConfigError(f"learner {config.learner!r} is not one of: {', '.join(LEARNERS)}")
    positive = {
        "sac.batch_size": s.batch_size,
        "td3.batch_size": d.batch_size,
        "td3.actor_learning_rate": d.actor_learning_rate,
        "td3.critic_learning_rate": d.critic_learning_rate,
        "td3.policy_delay": d.policy_delay,
        "td3.reward_scale": d.reward_scale,
        "hiro.high_level_seconds": h.high_level_seconds,
        "hiro.goal_range": h.goal_range,
        "hiro.correction_candidates": h.correction_candidates,
        "hiro.high_update_period": h.high_update_period,
        "sac.learning_rate": s.learning_rate,
        "sac.init_alpha": s.init_alpha,
        "sac.reward_scale": s.reward_scale,
        "composite.temperature": c.temperature,
        "composite.lstm_units": c.lstm_units,
        "composite.attention_units": c.attention_units,
        "train.num_envs": t.num_envs,
        "train.epochs": t.epochs,
        "train.steps_per_epoch": t.steps_per_epoch,
        "train.updates_per_step": t.updates_per_step,
        "train.buffer_size": t.buffer_size,
        "train.eval_episodes": t.eval_episodes,
        "train.seeds": t.seeds,
        "train.checkpoint_every": t.checkpoint_every,
        "train.devices": t.devices,
    }
    for name, value in positive.items():
        if not value > 0:
            raise ConfigError(f"{name} must be > 0, got {value}")
    for section, cfg in (("sac", s), ("td3", d)):
        if not 0.0 <= cfg.discount <= 1.0:
            raise ConfigError(f"{section}.discount must be in [0, 1], got {cfg.discount}")
        if not 0.0 < cfg.tau <= 1.0:
            raise ConfigError(f"{section}.tau must be in (0, 1], got {cfg.tau}")
    for name, value in (("td3.target_noise", d.target_noise), ("td3.target_noise_clip", d.target_noise_clip),
                        ("td3.exploration_noise", d.exploration_noise), ("hiro.goal_noise", h.goal_noise),
                        ("hiro.goal_target_noise", h.goal_target_noise or 0.0),
                        ("hiro.goal_target_noise_clip", h.goal_target_noise_clip or 0.0),
                        ("hiro.high_reward_scale", h.high_reward_scale)):
        if value < 0:
            raise ConfigError(f"{name} must be >= 0, got {value}")
    if d.loss not in TD3_LOSSES:
        raise ConfigError(f"td3.loss {d.loss!r} is not one of: {', '.join(TD3_LOSSES)}")
    if h.goal_space not in GOAL_SPACES:
        raise ConfigError(f"hiro.goal_space {h.goal_space!r} is not one of: {', '.join(GOAL_SPACES)}")
    if h.correction_step_seconds is not None and not h.correction_step_seconds > 0:
        raise ConfigError(f"hiro.correction_step_seconds must be > 0 seconds (or None: every action), "
                          f"got {h.correction_step_seconds}")
    if h.weight_time_constant is not None:
        if not h.weight_time_constant > 0:
            raise ConfigError(f"hiro.weight_time_constant must be > 0 seconds (or None: off), got {h.weight_time_constant}")
        if config.learner != "hiro" or config.policy != "composite" or c.variant != "paper" \
                or c.architecture not in WEIGHTED_ARCHITECTURES:
            raise ConfigError("hiro.weight_time_constant smooths the composite's skill weights: it needs learner=hiro, "
                              "policy=composite, composite.variant=paper and a weighting composite.architecture "
                              f"({', '.join(WEIGHTED_ARCHITECTURES)}), got learner={config.learner}, "
                              f"policy={config.policy}, variant={c.variant}, architecture={c.architecture}")
    if config.learner == "hiro" and t.devices > 1:
        raise ConfigError("learner hiro runs on one device (train.devices=1): its goal relabelling reads "
                          "whole c-step segments of the replay, which data parallelism splits by env")
    batch = batch_size(config)
    if not 0 <= t.seed <= MAX_SEED:
        raise ConfigError(f"train.seed must be in [0, {MAX_SEED}], got {t.seed}")
    if t.buffer_size < batch:
        raise ConfigError(f"train.buffer_size ({t.buffer_size}) is smaller than one batch "
                          f"({batch_section(config)}.batch_size={batch})")
    if t.warmup_steps < 0:
        raise ConfigError(f"train.warmup_steps must be >= 0, got {t.warmup_steps}")
    if t.episode_length is not None and t.episode_length <= 0:
        raise ConfigError(f"train.episode_length must be > 0, got {t.episode_length}")
    if t.steps_per_epoch < t.num_envs:
        raise ConfigError(f"train.steps_per_epoch ({t.steps_per_epoch}) must be at least train.num_envs ({t.num_envs})")
    if max(t.warmup_steps, t.num_envs) > t.buffer_size:
        raise ConfigError(f"train.buffer_size ({t.buffer_size}) must hold the warm-up ({t.warmup_steps} steps)")
    total = t.warmup_steps + t.num_envs + t.epochs * t.steps_per_epoch
    if total > MAX_ENV_STEPS:
        raise ConfigError(f"train.epochs x train.steps_per_epoch + train.warmup_steps ({total:,}) must be at most "
                          f"{MAX_ENV_STEPS:,} env steps per trial (the device counts them in int32)")
    for name, value in (("train.num_envs", t.num_envs), (f"{batch_section(config)}.batch_size", batch),
                        ("train.eval_episodes", t.eval_episodes)):
        if value % t.devices:
            raise ConfigError(f"{name} ({value}) must split evenly over train.devices={t.devices}")
    if c.architecture not in ARCHITECTURES:
        raise ConfigError(f"composite.architecture {c.architecture!r} is not one of: {', '.join(ARCHITECTURES)}")
    if t.cache_skill_outputs not in SKILL_CACHE:
        raise ConfigError(f"train.cache_skill_outputs {t.cache_skill_outputs!r} is not one of: {', '.join(SKILL_CACHE)}")
    if c.variant not in VARIANTS:
        raise ConfigError(f"composite.variant {c.variant!r} is not one of: {', '.join(VARIANTS)}")
    if config.policy not in POLICIES:
        raise ConfigError(f"policy {config.policy!r} is not one of: {', '.join(POLICIES)}")
    for name, widths in (("sac.hidden", s.hidden), ("td3.hidden", d.hidden), ("composite.decoder_layers", c.decoder_layers)):
        if not widths or any(w <= 0 for w in widths):
            raise ConfigError(f"{name} must be one or more positive layer widths, got {widths}")
    if s.weight_noise_hold < 1:
        raise ConfigError(f"sac.weight_noise_hold must be >= 1 (steps one draw of the weight noise is held), "
                          f"got {s.weight_noise_hold}")
    if s.weight_noise_hold > 1:
        if config.learner != "sac" or config.policy != "composite" or c.variant != "paper" \
                or c.architecture not in WEIGHTED_ARCHITECTURES:
            raise ConfigError("sac.weight_noise_hold > 1 holds the composite's gumbel weight noise: it needs "
                              "learner=sac, policy=composite, composite.variant=paper and a weighting "
                              f"architecture ({', '.join(WEIGHTED_ARCHITECTURES)})")
        if t.devices > 1:
            raise ConfigError("sac.weight_noise_hold > 1 runs on one device (train.devices=1): the held noise "
                              "is per-env memory, which the data-parallel loop does not shard")
    if config.skills is not None and not config.skills:
        raise ConfigError("skills must name at least one skill, or be none for all of the scene's skills")
    return config


def batch_section(config: Config) -> str:
    """The config section whose batch size and networks the learner uses: SAC's, or TD3's
    (for TD3 and for both of HIRO's levels)."""
    return "sac" if config.learner == "sac" else "td3"


def batch_size(config: Config) -> int:
    """The learner's minibatch size (``sac.batch_size`` or ``td3.batch_size``)."""
    return getattr(config, batch_section(config)).batch_size


def hidden(config: Config) -> tuple[int, ...]:
    """The learner's MLP widths (a flat policy's and the critics')."""
    return getattr(config, batch_section(config)).hidden


# ---- resuming ---------------------------------------------------------------------------

# Fields a resumed run cannot change, with what they fix. Everything else (epochs, learning
# rate, batch size, updates per step, evaluation, ...) may change between sittings.
FIXED_ON_RESUME = {
    "env": "the scene",
    "scene.distance_reward": "the task's reward",
    "policy": "the policy",
    "skills": "the composed skills",
    "skill_dir": "the composed skills",
    "sac.hidden": "the networks' shapes",
    "sac.value_network": "the networks the state holds",
    "learner": "the learner and its state",
    "td3.hidden": "the networks' shapes",
    "hiro.goal_space": "the goals' shape",
    "hiro.weight_time_constant": "the low level's observation and policy",
    "composite.architecture": "the networks' shapes",
    "composite.variant": "the policy",
    "composite.lstm_units": "the networks' shapes",
    "composite.decoder_layers": "the networks' shapes",
    "composite.attention_units": "the networks' shapes",
    "train.num_envs": "the env and replay shapes",
    "train.buffer_size": "the replay's shape",
    "train.cache_skill_outputs": "the replay's contents",
    "train.seeds": "the number of trials",
    "train.seed": "the run's random streams",
    "runs_dir": "the run's folder",
    "run_name": "the run's folder",
}


def resolve(config: Config) -> Config:
    """``config`` with its "auto" choices made (see ``TrainConfig.cache_skill_outputs``)."""
    t = config.train
    if t.cache_skill_outputs != "auto":
        return config
    try:
        cheaper = config.policy == "composite" and t.num_envs < 2 * batch_size(config) * t.updates_per_step
    except TypeError:  # a value of the wrong type, which validate names
        return config
    return dataclasses.replace(config, train=dataclasses.replace(t, cache_skill_outputs="on" if cheaper else "off"))


def check_resume(saved: Config, config: Config) -> None:
    """Refuses a resumed config that changes what the saved state was built for."""
    before = {name: value for name, value, _ in _fields(saved)}
    for name, value, _ in _fields(config):
        if name in FIXED_ON_RESUME and before[name] != value:
            raise ConfigError(f"cannot resume with {name}={_show(value)}: the run was trained with "
                              f"{name}={_show(before[name])}, which sets {FIXED_ON_RESUME[name]}; "
                              f"start a new run to change it")


def _show(value) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


# ---- overrides ------------------------------------------------------------------------


def _convert(text: str, annotation, name: str):
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Union and type(None) in args:  # Optional[X]
        if text.lower() in ("none", "null", ""):
            return None
        return _convert(text, next(a for a in args if a is not type(None)), name)
    if origin is tuple:
        item = args[0]
        parts = [p for p in text.replace("(", "").replace(")", "").split(",") if p.strip()]
        return tuple(_convert(p.strip(), item, name) for p in parts)
    try:
        if annotation is bool:
            if text.lower() in ("true", "1", "yes"):
                return True
            if text.lower() in ("false", "0", "no"):
                return False
            raise ValueError(text)
        if annotation is int:
            return int(float(text)) if float(text).is_integer() else int(text)
        if annotation is float:
            return float(text)
        if annotation is str:
            return text
    except ValueError:
        raise ConfigError(f"{name}={text!r}: expected a value of type {annotation.__name__}") from None
    raise ConfigError(f"{name}: cannot set a field of type {annotation}")


def apply_overrides(config: Config, overrides: list[str]) -> Config:
    for word in overrides:
        if "=" not in word:
            raise ConfigError(f"override {word!r} is not of the form section.field=value")
        path, text = word.split("=", 1)
        parts = path.strip().split(".")
        config = _set(config, parts, text, path)
    return config


def _set(obj, parts, text, full):
    hints = typing.get_type_hints(type(obj))
    names = [f.name for f in dataclasses.fields(obj)]
    if parts[0] in RETIRED.get(type(obj), {}):
        raise ConfigError(f"{full!r} was removed: {RETIRED[type(obj)][parts[0]][1]}")
    if parts[0] not in names:
        raise ConfigError(f"unknown config field {full!r}; fields here: {', '.join(names)}")
    current = getattr(obj, parts[0])
    if len(parts) == 1:
        if dataclasses.is_dataclass(current):
            raise ConfigError(f"{full!r} is a section; set one of its fields, e.g. {full}.{dataclasses.fields(current)[0].name}=...")
        return dataclasses.replace(obj, **{parts[0]: _convert(text, hints[parts[0]], full)})
    if not dataclasses.is_dataclass(current):
        raise ConfigError(f"{'.'.join(parts[:1])!r} in {full!r} has no sub-fields")
    return dataclasses.replace(obj, **{parts[0]: _set(current, parts[1:], text, full)})


# Fields removed after runs were saved with them: the one value a saved config may still hold
# (the behaviour that stayed, so from_dict drops it) and why the field went.
RETIRED = {
    SACConfig: {
        "fused_policy_pass": (False, "one policy pass over s and s' made the composite's update 0.77x "
                                     "as fast on an H200 (results/PERF.md)"),
        "flat_optimizer": (False, "Adam over one raveled vector per tree gained nothing consistent "
                                  "on an H200 (results/PERF.md)"),
    },
}


def to_dict(config) -> dict:
    return dataclasses.asdict(config)


def from_dict(data: dict, cls=Config):
    """The config saved by ``to_dict``; a key it does not know is an error, not a default."""
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping of {cls.__name__} fields, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    for name, (kept, why) in RETIRED.get(cls, {}).items():
        if name in data:
            if data[name] != kept or type(data[name]) is not type(kept):
                raise ConfigError(f"{cls.__name__}.{name}={data[name]!r} can no longer be loaded: {why}; "
                                  f"only {kept!r}, the behaviour kept, loads")
            data = {k: v for k, v in data.items() if k != name}
    unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
    if unknown:
        raise ConfigError(f"unknown {cls.__name__} field(s) {', '.join(unknown)}; "
                          f"fields: {', '.join(f.name for f in dataclasses.fields(cls))}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value = data[f.name]
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            value = from_dict(value, hint)
        elif value is not None and (typing.get_origin(hint) is tuple or tuple in typing.get_args(hint)
                                    or any(typing.get_origin(a) is tuple for a in typing.get_args(hint))):
            value = tuple(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def read_json(path) -> dict:
    """A saved config file's JSON (``config.json``); a damaged one is a one-line ConfigError."""
    try:
        return json.loads(pathlib.Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ConfigError(f"{path} is not valid JSON ({err.msg}, line {err.lineno}); fix or restore it") from None


def dumps(config: Config) -> str:
    return json.dumps(to_dict(config), indent=2)
