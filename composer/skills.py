"""Skills as files: a frozen tanh-Gaussian policy plus a small JSON manifest.

A skill is any pure function from its part of the observation to the mean and log-std
of a tanh-Gaussian. On disk it is ``<name>.msgpack`` (flax-serialised parameters) beside
``<name>.json`` (the manifest: scene, observation slice, network, training, versions,
evaluation). Loading checks the manifest against the scene that will use the skill.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import tempfile
import warnings
from typing import Any, Sequence

import flax.serialization
import jax
import jax.numpy as jnp

from composer.networks import GaussianHead

FORMAT_VERSION = 1
SHIPPED_DIR = pathlib.Path(__file__).parent / "skill_files"
NETWORK_KINDS = ("tanh_gaussian_mlp",)


class SkillError(ValueError):
    """A skill file that is missing, malformed, or does not fit the scene."""


class SkillQualityWarning(UserWarning):
    """A skill whose recorded evaluation missed one of its behaviour checks."""


@dataclasses.dataclass(frozen=True)
class Skill:
    manifest: dict
    params: Any

    @property
    def name(self) -> str:
        return self.manifest["name"]

    @property
    def module(self) -> GaussianHead:
        net = self.manifest["network"]
        return GaussianHead(action_size=net["action_size"], hidden=tuple(net["hidden"]))

    def distribution(self, skill_obs: jax.Array):
        return self.module.apply(self.params, skill_obs)


def make_manifest(*, name, scene, task, observation_size, action_size, hidden, training, evaluation) -> dict:
    import mujoco

    return {
        "format": FORMAT_VERSION,
        "name": name,
        "scene": scene,
        "task": task,
        "observation": {"slice": [0, observation_size], "size": observation_size},
        "network": {
            "kind": "tanh_gaussian_mlp",
            "observation_size": observation_size,
            "action_size": action_size,
            "hidden": list(hidden),
        },
        "training": training,
        "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "flax": flax.__version__},
        "evaluation": evaluation,
    }


def write_atomic(path: pathlib.Path, payload: bytes) -> None:
    """Writes ``payload`` to ``path`` through a temporary file: a kill leaves the old file whole."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def save(skill: Skill, directory: str | os.PathLike) -> pathlib.Path:
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    params = jax.device_get(skill.params)
    write_atomic(directory / f"{skill.name}.msgpack", flax.serialization.to_bytes(params))
    write_atomic(directory / f"{skill.name}.json", (json.dumps(skill.manifest, indent=2) + "\n").encode())
    return directory / f"{skill.name}.json"


def skill_directory(scene: str, root: str | os.PathLike | None = None) -> pathlib.Path:
    return pathlib.Path(root) / scene if root is not None else SHIPPED_DIR / scene


def load(scene: str, name: str, root: str | os.PathLike | None = None) -> Skill:
    """Loads skill ``name`` of ``scene`` and checks its manifest and parameter shapes."""
    directory = skill_directory(scene, root)
    manifest_path, params_path = directory / f"{name}.json", directory / f"{name}.msgpack"
    if not manifest_path.exists() or not params_path.exists():
        have = sorted(p.stem for p in directory.glob("*.json")) if directory.exists() else []
        raise SkillError(
            f"skill {name!r} of scene {scene!r} not found in {directory} (need {name}.json and {name}.msgpack); "
            f"skills there: {', '.join(have) or 'none'}. Train them with: make skills ENV={scene}"
        )
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != FORMAT_VERSION:
        raise SkillError(f"{manifest_path}: format {manifest.get('format')!r}, this version reads {FORMAT_VERSION}")
    if manifest.get("scene") != scene:
        raise SkillError(f"{manifest_path}: trained for scene {manifest.get('scene')!r}, not {scene!r}")
    net = manifest["network"]
    if net.get("kind") not in NETWORK_KINDS:
        raise SkillError(f"{manifest_path}: network kind {net.get('kind')!r} not one of {NETWORK_KINDS}")
    module = GaussianHead(action_size=net["action_size"], hidden=tuple(net["hidden"]))
    template = module.init(jax.random.key(0), jnp.zeros((1, net["observation_size"])))
    try:
        params = flax.serialization.from_bytes(template, params_path.read_bytes())
    except (ValueError, KeyError) as err:
        raise SkillError(f"{params_path}: parameters do not match the manifest's network {net}: {err}") from None
    expected = jax.tree.map(jnp.shape, template)
    got = jax.tree.map(jnp.shape, params)
    if expected != got:
        raise SkillError(f"{params_path}: parameter shapes {got} differ from the manifest's network {expected}")
    evaluation = manifest.get("evaluation", {})
    if evaluation.get("passed") is False:
        failed = [f"{c['figure']} = {c['value']:.3f} (needs {c['op']} {c['threshold']:.3f})"
                  for c in evaluation.get("checks", []) if not c["passed"]]
        warnings.warn(f"skill {scene}/{name} did not pass its behaviour checks: {'; '.join(failed)}. "
                      f"Retrain it with: make skills ENV={scene}", SkillQualityWarning, stacklevel=2)
    return Skill(manifest, params)


class SkillSet:
    """An ordered set of frozen skills, evaluated together.

    ``distributions(skill_obs)`` returns means and log-stds of shape (..., N, A). Skills
    with the same network are stacked and evaluated with one vmap.
    """

    def __init__(self, skills: Sequence[Skill]):
        if not skills:
            raise SkillError("a composite policy needs at least one skill")
        self.skills = tuple(skills)
        sizes = {(s.manifest["network"]["observation_size"], s.manifest["network"]["action_size"]) for s in skills}
        if len(sizes) != 1:
            raise SkillError(f"skills disagree on (observation size, action size): {sorted(sizes)}")
        (self.observation_size, self.action_size), = sizes
        shapes = {str(jax.tree.map(jnp.shape, s.params)) for s in skills}
        self._stacked = None
        if len(shapes) == 1:
            self._stacked = jax.tree.map(lambda *x: jnp.stack(x), *[s.params for s in skills])

    def __len__(self) -> int:
        return len(self.skills)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.skills]

    def check_scene(self, scene_name: str, skill_obs_size: int, action_size: int) -> None:
        if (self.observation_size, self.action_size) != (skill_obs_size, action_size):
            raise SkillError(
                f"skills {self.names} take observations of size {self.observation_size} and act in {self.action_size} "
                f"dimensions, but scene {scene_name!r} gives skills observations of size {skill_obs_size} and "
                f"actions of size {action_size}"
            )

    def distributions(self, skill_obs: jax.Array):
        if self._stacked is not None:
            module = self.skills[0].module
            mean, log_std = jax.vmap(module.apply, in_axes=(0, None), out_axes=-2)(self._stacked, skill_obs)
        else:
            outs = [s.distribution(skill_obs) for s in self.skills]
            mean = jnp.stack([o[0] for o in outs], axis=-2)
            log_std = jnp.stack([o[1] for o in outs], axis=-2)
        # Skills stay frozen: no gradient reaches them through the composite's losses.
        return jax.lax.stop_gradient(mean), jax.lax.stop_gradient(log_std)


def load_set(scene: str, names: Sequence[str], root=None) -> SkillSet:
    return SkillSet([load(scene, n, root) for n in names])
