"""Policies as three pure functions: ``init``, ``sample`` (acting and learning) and ``mode``.

``sample(params, obs, key, features=None) -> (action, log_prob, info)`` draws a
reparameterised action and the log-density a learner uses; ``mode(params, obs,
features=None, context=None) -> (action, info)`` is the deterministic action for
evaluation. ``info`` carries the composite's weights. ``features(obs)`` (``None`` for a
flat policy) is the frozen, parameter-free part of the composite's computation, the
skills' distributions: passed back as ``features``, it is not recomputed (the replay can
store it). ``context(params, obs, features=None)`` (``None`` for a flat policy) is the part
of ``mode`` that does not read the goal part of ``obs``: ``mode(p, o, f, context(p, o, f))``
equals ``mode(p, o, f)``, and a context computed once per state serves every goal pursued
from it (HIRO's off-policy correction scores many candidate goals per state).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from composer import distributions as D
from composer.config import WEIGHTED_ARCHITECTURES, CompositeConfig
from composer.networks import CompositeNetwork, GaussianHead, flatten_batch
from composer.skills import SkillSet


class Policy(NamedTuple):
    init: Callable
    sample: Callable
    mode: Callable
    features: Callable | None = None
    context: Callable | None = None
    # ``weight_noise(key, batch_shape)``: the composite's gumbel noise on its skill scores, as
    # ``sample`` draws it; ``sample(..., weight_noise=g)`` uses ``g`` instead, so a learner can
    # hold one draw over several steps (sac.weight_noise_hold). None: no such noise.
    weight_noise: Callable | None = None


def sample_each(policy: Policy, params, obs: jax.Array, keys: jax.Array, features=None, weight_noise=None):
    """``policy.sample`` with one key per row of ``obs``: the noise a row gets does not depend
    on the rows batched with it, so a batch split over devices draws what it draws whole.
    ``features``: ``policy.features(obs)`` already computed, or ``None`` (or ``()``).
    ``weight_noise``: one row of the composite's weight noise per row of ``obs`` to use instead
    of drawing it (``Policy.weight_noise``), or ``None``."""
    one = lambda tree: jax.tree.map(lambda x: x[None], tree)  # noqa: E731
    cached = None if features is None or not jax.tree.leaves(features) else features
    extra = {} if weight_noise is None else {"weight_noise": weight_noise}

    def row(o, f, k, e):
        return policy.sample(params, o[None], k, None if f is None else one(f), **one(e))

    out = jax.vmap(row, in_axes=(0, None if cached is None else 0, 0, 0))(obs, cached, keys, extra)
    return jax.tree.map(lambda x: x[:, 0], out)


def flat_policy(action_size: int, hidden=(256, 256)) -> Policy:
    """A plain tanh-Gaussian MLP: the skills themselves and the flat SAC baseline."""
    net = GaussianHead(action_size=action_size, hidden=tuple(hidden))

    def init(key, obs):
        return net.init(key, obs)

    def sample(params, obs, key, features=None):
        mean, log_std = net.apply(params, obs)
        action, log_prob = D.tanh_gaussian_sample(key, mean, log_std)
        return action, log_prob, {}

    def mode(params, obs, features=None, context=None):
        mean, _ = net.apply(params, obs)
        return jnp.tanh(mean), {}

    return Policy(init, sample, mode)


def composite_policy(skills: SkillSet, skill_obs_size: int, config: CompositeConfig) -> Policy:
    """The composition of frozen ``skills`` (see ``CompositeNetwork`` for the architectures).

    Paper variant, weighting architectures: w = gumbel-softmax(q / T) while sampling and
    softmax(q / T) in ``mode``; the executed action is a = tanh(sum_i w_i u_i) with
    u_i ~ N(mu_i, sigma_i) the skills' pre-squash Gaussians, which is tanh-N(sum w mu,
    sqrt(sum w^2 sigma^2)). Its log-density is exact given the sampled weights; the
    marginal over the gumbel noise has no closed form, and the density given w is a
    lower bound on its entropy (H(a|w) <= H(a)), so SAC's entropy term stays a valid,
    slightly conservative bonus. The encoder reads each skill's (mu_i, log sigma_i).

    Released variant: w = softmax(q / T) with no noise, the encoder reads sampled skill
    actions a_i, the action is sum_i w_i a_i, and log-prob is the mixture density
    log sum_i w_i p_i(a) (the authors' formula, an approximation).

    Direct architectures (no_attention, no_attention_no_brnn) output a tanh-Gaussian
    themselves, with its exact density.

    ``context(params, obs, cached=None)``: everything ``mode`` computes before the goal
    enters, the skills' distributions, the encodings ``mode`` reads and the network's
    ``encode_skills``, with the batch shape of ``obs``; it reads only the skill part of
    ``obs``. ``mode(params, obs, cached, context)`` then runs only the network's ``decide``
    and equals ``mode(params, obs, cached)``: one context per state serves many goals.
    """
    action_size = skills.action_size
    net = CompositeNetwork(
        action_size=action_size,
        architecture=config.architecture,
        lstm_units=config.lstm_units,
        decoder_layers=tuple(config.decoder_layers),
        attention_units=config.attention_units,
    )
    weighted = config.architecture in WEIGHTED_ARCHITECTURES
    released = config.variant == "released"
    temperature = config.temperature

    @jax.named_scope("skills")
    def features(obs):
        """The skills' (means, log-stds), (..., N, A) each: frozen, so the replay may keep them."""
        return skills.distributions(obs[..., :skill_obs_size])

    def skill_dists(obs, cached=None):
        return features(obs) if cached is None else cached

    @jax.named_scope("composite_network")
    def apply(params, obs, encodings):
        flat_obs, restore = flatten_batch(obs, 1)
        flat_enc, _ = flatten_batch(encodings, 2)
        return jax.tree.map(restore, net.apply(params, flat_obs, flat_enc))

    @jax.named_scope("composite_network")
    def encode_skills(params, encodings):
        flat_enc, restore = flatten_batch(encodings, 2)
        return jax.tree.map(restore, net.apply(params, flat_enc, method=CompositeNetwork.encode_skills))

    @jax.named_scope("composite_network")
    def decide(params, obs, encoded):
        """The network's ``decide``; ``encoded``'s leaves have the batch shape of ``obs``, then their own."""
        flat_obs, restore = flatten_batch(obs, 1)
        batch_dims = obs.ndim - 1
        flat = jax.tree.map(lambda x: flatten_batch(x, x.ndim - batch_dims)[0], encoded)
        return jax.tree.map(restore, net.apply(params, flat_obs, flat, method=CompositeNetwork.decide))

    def encode(means, log_stds, key):
        if released:
            if key is None:
                return jnp.tanh(means)
            return D.tanh_gaussian_sample(key, means, log_stds)[0]
        return jnp.concatenate([means, log_stds], axis=-1)

    def init(key, obs):
        means, log_stds = features(obs)
        flat_obs, _ = flatten_batch(obs, 1)
        flat_enc, _ = flatten_batch(encode(means, log_stds, None), 2)
        return net.init(key, flat_obs, flat_enc)

    def weight_noise(key, batch_shape):
        return jax.random.gumbel(key, tuple(batch_shape) + (len(skills),))

    def sample(params, obs, key, cached=None, weight_noise=None):
        """``weight_noise``: the gumbel noise on the scores (batch shape of ``obs``, then the
        skills), by default drawn from ``key`` (the same draw as ``weight_noise(key')``)."""
        skill_key, weight_key, action_key = jax.random.split(key, 3)
        means, log_stds = skill_dists(obs, cached)
        encodings = encode(means, log_stds, skill_key)
        out = apply(params, obs, encodings)
        if not weighted:
            action, log_prob = D.tanh_gaussian_sample(action_key, out["mean"], out["log_std"])
            return action, log_prob, {}
        if released:
            weights = D.gumbel_softmax(None, out["logits"], temperature)
            action = jnp.sum(weights[..., None] * encodings, axis=-2)
            log_prob = D.tanh_mixture_log_prob(action, weights, means, log_stds)
            return action, log_prob, {"weights": weights}
        if weight_noise is None:
            weights = D.gumbel_softmax(weight_key, out["logits"], temperature)
        else:
            weights = jax.nn.softmax((out["logits"] + weight_noise) / temperature, axis=-1)
        mean, log_std = D.weighted_gaussian_sum(weights, means, log_stds)
        action, log_prob = D.tanh_gaussian_sample(action_key, mean, log_std)
        return action, log_prob, {"weights": weights}

    def goal_free_context(params, obs, cached=None):
        """What ``mode`` computes before the goal enters; it reads only the skill part of ``obs``."""
        means, log_stds = skill_dists(obs, cached)
        encodings = encode(means, log_stds, None)
        out = {"means": means, "log_stds": log_stds, "network": encode_skills(params, encodings)}
        if released:  # the executed action mixes the encodings themselves
            out["encodings"] = encodings
        return out

    def mode(params, obs, cached=None, context=None):
        # given a context, ``cached`` is not read: the context holds the skills' distributions
        if context is None:
            context = goal_free_context(params, obs, cached)
        out = decide(params, obs, context["network"])
        if not weighted:
            return jnp.tanh(out["mean"]), {}
        weights = D.gumbel_softmax(None, out["logits"], temperature)
        if released:
            return jnp.sum(weights[..., None] * context["encodings"], axis=-2), {"weights": weights}
        mean, _ = D.weighted_gaussian_sum(weights, context["means"], context["log_stds"])
        return jnp.tanh(mean), {"weights": weights}

    noisy = weighted and not released  # only the paper variant's weights carry noise
    return Policy(init, sample, mode, features, goal_free_context, weight_noise if noisy else None)


def smoothed_weights(previous: jax.Array, proposed: jax.Array, smoothing: float) -> jax.Array:
    """w_t = (1 - s) w_(t-1) + s w*: the executed skill weights following the proposed ones by
    an exponential average (rows still sum to 1). A row of ``previous`` that is all zeros has
    no weights yet (an episode's first step) and takes ``proposed`` as they are."""
    started = jnp.sum(previous, axis=-1, keepdims=True) > 0
    return jnp.where(started, (1.0 - smoothing) * previous + smoothing * proposed, proposed)


def smoothed_composite(policy: Policy, num_skills: int, smoothing: float) -> Policy:
    """The paper variant's composite (a weighting architecture) whose executed weights are
    ``smoothed_weights`` of its own: abrupt switches between skills throw the ant
    (``results/oracle_weights.md``), and weights that change over about a second keep it up.

    Its observation is the composite's followed by the weights executed at the previous step
    (``num_skills`` values; zeros at an episode's start), so a critic reading it stays Markov
    and the replay holds what each step executed. ``mode`` computes the composite's weights
    w* from the observation without that tail, executes w = smoothed_weights(w_prev, w*) and
    returns tanh(sum_i w_i mu_i) with ``info["weights"]`` = w (the carrier's next w_prev) and
    ``info["proposed_weights"]`` = w*. The gradient reaches the network through w*, scaled
    by ``smoothing``. Only ``mode`` (TD3's deterministic actor, HIRO's low level) is defined."""
    if not 0.0 < smoothing <= 1.0:
        raise ValueError(f"smoothing must be in (0, 1] (1: none), got {smoothing}")
    if policy.context is None:
        raise ValueError("smoothed_composite needs the composite policy (a flat policy has no skill weights)")

    def inner(obs):
        return obs[..., :-num_skills]

    def init(key, obs):
        return policy.init(key, inner(obs))

    def sample(params, obs, key, cached=None, weight_noise=None):
        raise NotImplementedError("smoothed weights are defined for the deterministic actor only (learner td3/hiro)")

    def mode(params, obs, cached=None, context=None):
        if context is None:
            context = policy.context(params, obs, cached)
        _, info = policy.mode(params, inner(obs), None, context)
        if "weights" not in info or "means" not in context or "encodings" in context:
            raise ValueError("smoothed_composite needs the paper variant with a weighting architecture")
        weights = smoothed_weights(obs[..., -num_skills:], info["weights"], smoothing)
        mean, _ = D.weighted_gaussian_sum(weights, context["means"], context["log_stds"])
        return jnp.tanh(mean), {"weights": weights, "proposed_weights": info["weights"]}

    # the composite's features and context read only the skill part, which leads the observation
    return Policy(init, sample, mode, policy.features, policy.context)
