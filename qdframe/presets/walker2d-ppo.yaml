# Brax's PPO on Walker 2D on the budget of walker2d-* (1000 generations of 128 episodes). Brax's notebook publishes SAC, not PPO, for its walker:
# these are its ant's PPO settings with 2048 envs (its other 1000-step locomotion tasks) and the notebook walker's reward scaling 5.
env: {name: walker2d}
algorithm: {name: ppo, num_envs: 2048, minibatch_size: 1024, unroll_length: 5, num_minibatches: 32, num_updates_per_batch: 4, discounting: 0.97, learning_rate: 0.0003, entropy_cost: 0.01, reward_scaling: 5, normalize_observations: true}
batch_size: 128
generations: 1000
