# Brax's PPO on Point-Maze (the paper's baseline), on the transition budget of pointmaze-pga-*: (1 + 1000) x 128 episodes of 200 steps.
# The algorithm's defaults: 256 envs, 20-step unrolls, 8 minibatches of 128, so one training step (20480 transitions) stays within one QD generation (25600).
env: {name: point-maze}
algorithm: {name: ppo}
batch_size: 128
generations: 1000
