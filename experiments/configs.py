"""One config per paper experiment, with the paper's defaults except where a line says why.

``EXPERIMENTS[env]`` is what ``make train ENV=env`` runs; ``SKILLS[env]`` what
``make skills ENV=env`` runs. Both are overridable from the command line.
"""

from __future__ import annotations

import dataclasses

from composer.config import CompositeConfig, Config, HIROConfig, SACConfig, TD3Config, TrainConfig

# Multi-goal point mass (paper section 5.3). Composite SAC over the four shipped skills.
# The paper's SAC values (lr 3e-4, gamma 0.99, tau 0.005, batch 256, T = 0.5), with a
# shorter run and smaller replay than its 1e6: the whole job fits a 2-core CPU.
POINTMASS = Config(
    env="pointmass",
    policy="composite",
    sac=SACConfig(batch_size=256, init_alpha=0.1),
    composite=CompositeConfig(),
    train=TrainConfig(num_envs=16, epochs=20, steps_per_epoch=1600, updates_per_step=2,
                      buffer_size=100_000, warmup_steps=1000, eval_episodes=100, seeds=3),
)

# Two seeds of each of the four skills in one program; the better one by its checks is kept.
POINTMASS_SKILLS = Config(
    env="pointmass",
    policy="flat",
    sac=SACConfig(batch_size=256, init_alpha=0.1),
    train=TrainConfig(num_envs=16, epochs=5, steps_per_epoch=1600, updates_per_step=4,
                      buffer_size=100_000, warmup_steps=1000, eval_episodes=32, seeds=2),
)

# The skills below are sized for one GPU: each family's skills train together, several
# seeds each, in one vmapped program, within the paper's budgets (ant and cheetah 0.25M env
# steps per skill, pusher 0.1M) and with many gradient updates per env step instead of
# more env steps (SAC's sample efficiency is what the budget buys). Seeds cost little
# there: 16 trials of the ant took 184 s on an H100, 8 took 144 s. On a CPU pass smaller
# values, e.g. train.epochs=2 train.seeds=1.
GPU_SKILLS = Config(
    env="ant",
    policy="flat",
    sac=SACConfig(batch_size=256, hidden=(256, 256), init_alpha=0.1),
    train=TrainConfig(num_envs=64, epochs=20, steps_per_epoch=12160, updates_per_step=64,
                      buffer_size=250_000, warmup_steps=5120, eval_episodes=64, seeds=2,
                      checkpoint_every=5),
)

# The paper's ant (up, down, left, right) acts every 0.02 s, so SAC's 0.99 looks 2 s ahead
# (Gym's ant, at 0.05 s, 5 s). At 0.995 (4 s) its 16 trials stayed up longer at equal
# steps: 0.59 +- 0.07 of the episode against 0.48 +- 0.08 and 0.49 +- 0.11 in two runs at
# 0.99 (H100, 211,840 env steps; results/skills_ant_attempts.md, L and M). Run to the end
# (O, P), the kept skills stayed up 77-90% of their episodes against 65-69% at 0.99.
# Eight seeds: under the ant's reward with its control cost of 0.3 (AntMove.STANDARD_REWARD)
# trials differ more (training evaluation 0.73 +- 0.16 of the episode up, 1.05 +- 0.22 m/s),
# and the best of 8 met every check for up, down and right (attempt S, 32 trials, 203 s of
# training on an H100); left needed the best of 12 more (T).
ANT_SKILLS = dataclasses.replace(GPU_SKILLS, sac=dataclasses.replace(GPU_SKILLS.sac, discount=0.995),
                                 train=dataclasses.replace(GPU_SKILLS.train, seeds=8))

# The pusher's two skills (push down, push left): the released 128x128 networks, 0.1M steps.
PUSHER_SKILLS = dataclasses.replace(
    GPU_SKILLS, env="pusher", sac=dataclasses.replace(GPU_SKILLS.sac, hidden=(128, 128)),
    # One update per env step: at one per two, push left ended 0.25 from its line after 0.1M
    # steps (CPU, 16 envs); at one per step, 0.09. Four seeds: push left's vary widely (this
    # config on the CPU, last training evaluation: 0.09, 0.13, 0.26 and 1.83 from its line; push
    # down's 0.05-0.28), and with 64 envs and 2 seeds both skills missed on an H100 (0.119,
    # 0.152). With 16 envs both met on an H100 (0.039, 0.057 from their lines), in 99 s of
    # training for the 8 trials (results/skills_gpu.md).
    train=dataclasses.replace(GPU_SKILLS.train, num_envs=16, epochs=10, steps_per_epoch=9472,
                              updates_per_step=16, warmup_steps=2000, buffer_size=100_000, seeds=4),
)

# The half-cheetah's two skills (run, jump). Six seeds: of six trials of run on an H100,
# four reached 5.85-6.16 m/s and two stayed near 4.4 (211,840 env steps).
CHEETAH_SKILLS = dataclasses.replace(GPU_SKILLS, env="halfcheetah",
                                     train=dataclasses.replace(GPU_SKILLS.train, seeds=6))

# Composite HIRO (the paper's Algorithm 2) on HIRO's three ant scenes, the 150-torque ant and
# its four shipped skills. HIRO's reference values (TD3 300-300 at both levels, lr 1e-4 /
# 1e-3, a goal every second, goals ±10 m, 0.1 x the rewards for the high level, 10
# relabelling candidates, the high level trained once per 10 low-level updates) and the
# paper's minibatch of 128, except:
# - many envs and one update per 4 env steps instead of HIRO's one env and one update per
#   step, so 10M env steps (the paper's budget) fit GPU minutes rather than days (the high
#   level then gets 1.25 updates per decision of 50 steps, HIRO's 1 per 10 steps);
# - a replay of 1M steps (HIRO: 200k) across 256 envs holds the last 3,900 steps per env;
# - exploration noise 1/30 of the torque range: HIRO's 1 unit of its ±30 ant.
# Not yet tuned on the GPU (results/hiro_*.md will say what was tried).
HIRO_ANT = Config(
    env="ant_maze",
    learner="hiro",
    policy="composite",
    # HIRO's code's noises in its ant's raw action units (±30): exploration 1, target
    # smoothing 0.2 clipped at 0.5 (TD3's own 0.2 of the range would be 30 times as large,
    # six times the exploration noise)
    td3=TD3Config(batch_size=128, exploration_noise=1.0 / 30.0, target_noise=0.2 / 30.0, target_noise_clip=0.5 / 30.0),
    hiro=HIROConfig(goal_target_noise=0.2, goal_target_noise_clip=0.5),
    train=TrainConfig(num_envs=256, epochs=100, steps_per_epoch=102_400, updates_per_step=64,
                      buffer_size=1_000_000, warmup_steps=25_600, eval_episodes=50, seeds=10,
                      checkpoint_every=5),
)

# The CPU stand-in: composite HIRO over the point mass's skills in a small maze. Sized for a
# 2-core CPU (a few minutes); the tests train a smaller copy of it.
POINTMASS_MAZE = Config(
    env="pointmass_maze",
    learner="hiro",
    policy="composite",
    td3=TD3Config(batch_size=128, hidden=(64, 64), actor_learning_rate=1e-3, exploration_noise=0.2),
    # a goal every 10 steps of 0.25 s, within the 2.5 m the mass covers in them. The high
    # level trains at every update: at HIRO's once per 10 it gets 0.25 updates per decision
    # here (the ant's config: 1.25, HIRO's reference 1), and composite HIRO ended its 32k
    # steps at success 0.00 +- 0.00, normalized distance 0.795 +- 0.017 (3 seeds, 2-core CPU,
    # commit 97c47a0), against 1.00 and 0.215 at every update (then; at 26ba141 and 6cd552f 0.53 +- 0.41 and
    # 0.278 +- 0.070, results/hiro_pointmass_maze.md; 164d403 on another host 0.67 +- 0.47 and
    # 0.207 +- 0.081: a seed's success flips between 0 and 1 from epoch to epoch, so three
    # seeds do not tell commits apart, results/cpu/hiro_pointmass_maze_rerun_164d403.md).
    hiro=HIROConfig(high_level_seconds=2.5, goal_range=2.5, goal_noise=0.5, high_update_period=1),
    train=TrainConfig(num_envs=16, epochs=20, steps_per_epoch=1600, updates_per_step=4, buffer_size=100_000,
                      warmup_steps=1600, eval_episodes=32, seeds=3),
)

# Table 1 (the paper's section 5.1): composite SAC over the scene family's shipped skills,
# ten seeds in one vmapped program, on Ant Random Goal, Ant Cross Maze, Pusher and HalfCheetah
# Hurdle. The paper's SAC values (lr 3e-4, gamma 0.99, tau 0.005, batch 256, reward scale 5,
# T = 0.5), with these differences and their reasons:
# - 1M env steps per trial (the paper trains 3M): one scene's ten seeds should fit about 15
#   minutes of one GPU (the issue's target), and the paper's composite learnt "in merely a few
#   thousand training steps" (its Fig. 3);
# - 128 envs stepping together and one gradient update per 4 env steps (the paper: one env,
#   one update per step): the H200 probe ran 128 x 1/4 at 14-20k env steps/s for two
#   seeds (its Hurdle composite reached success 0.84 in 0.6M steps);
# - learned alpha from 0.1 (the paper's released SAC v1 fixes the temperature);
# - a replay of 500k per trial (the paper: 1M): with the skills' outputs cached beside each
#   transition, ten trials' replay is about 4 GB, and a checkpoint (for --time-limit) writes it.
# - the temperature's target entropy (TABLE1_TARGET_ENTROPY) where SAC's -|A| is out of the
#   composite's reach or within half a nat of it (results/composite_entropy.md): the paper
#   variant's entropy given its weights is the frozen skills' spread shrunk by the blend, and
#   on the ant scenes no weighting reaches -8 (the highest measured: -8.4 on Random Goal,
#   -8.9 on Cross Maze), so a learned alpha grows by up to the learning rate in log alpha per
#   update (Adam), without end, 1.1 and 6.7 after 19k updates on the CPU, until the entropy
#   bonus outweighs the reward. There the target is -2|A|, which every weighting reaches, so
#   alpha falls and the gumbel noise on the weights explores (the CPU probe: 0.32 +- 0.08
#   against 0.44 +- 0.01, results/cpu/ant_random_goal_probe.md). The flat baselines and the
#   composites that output their own Gaussian keep -|A| (table1.methods).
# Measured on a GPU at these settings (H100): HalfCheetah Hurdle's composite, 0.097 +- 0.024 in
# 249 s (results/halfcheetah_hurdle.md); on Ant Random Goal (results/ant_random_goal.md):
# ten composite seeds trained in 285 s (compile included), normalized final distance 0.164 +-
# 0.037 after 1M steps, still falling; flat SAC, at one update per 4 env steps, made no
# progress (0.972 +- 0.028), nor at one update per env step (0.991 +- 0.048,
# results/ant_random_goal_flat_tuning.md). Pusher (results/pusher.md): composite 0.072 +- 0.016
# in 199 s, flat SAC 0.134 +- 0.063 (at reward scale 1: 0.142 +- 0.130,
# results/pusher_flat_tuning.md). Cross Maze (results/ant_cross_maze.md): composite 0.275 +-
# 0.043 in 292 s, still falling (12.2 s per epoch: the paper's budget, --paper-budget, is about
# 13 minutes), flat SAC 0.887 +- 0.043. Hurdle's flat SAC 0.514 +- 0.100, TRPO 0.388 +- 0.092,
# brax's PPO 0.854 +- 0.108.
TABLE1 = Config(
    env="ant_random_goal",
    policy="composite",
    sac=SACConfig(batch_size=256, reward_scale=5.0, init_alpha=0.1),
    composite=CompositeConfig(),
    train=TrainConfig(num_envs=128, epochs=20, steps_per_epoch=51_200, updates_per_step=32,
                      buffer_size=500_000, warmup_steps=10_240, eval_episodes=32, seeds=10,
                      checkpoint_every=5),
)
TABLE1_SCENES = ("ant_random_goal", "ant_cross_maze", "pusher", "halfcheetah_hurdle")
# sac.target_entropy per Table 1 scene (None: SAC's -|A|, which the Hurdle's composite reaches
# by 1.9 nats); Pusher's highest measured entropy is -2.9, 0.1 nat above its -3.
TABLE1_TARGET_ENTROPY = {"ant_random_goal": -16.0, "ant_cross_maze": -16.0, "pusher": -6.0,
                         "halfcheetah_hurdle": None}


def _table1(scene: str) -> Config:
    return dataclasses.replace(TABLE1, env=scene, sac=dataclasses.replace(
        TABLE1.sac, target_entropy=TABLE1_TARGET_ENTROPY[scene]))


EXPERIMENTS = {"pointmass": POINTMASS, "pointmass_maze": POINTMASS_MAZE,
               **{scene: _table1(scene) for scene in TABLE1_SCENES},
               "ant_maze": HIRO_ANT, "ant_push": dataclasses.replace(HIRO_ANT, env="ant_push"),
               "ant_fall": dataclasses.replace(HIRO_ANT, env="ant_fall")}
# HIRO's low-torque ant (gear 30) acts every 0.1 s: 0.99 already looks 10 s ahead.
ANT_LOW_TORQUE_SKILLS = dataclasses.replace(GPU_SKILLS, env="ant_low_torque")

SKILLS = {"pointmass": POINTMASS_SKILLS, "pusher": PUSHER_SKILLS, "ant": ANT_SKILLS,
          "ant_low_torque": ANT_LOW_TORQUE_SKILLS, "halfcheetah": CHEETAH_SKILLS}
