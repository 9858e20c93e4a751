# Brax's PPO on ant-trap with Brax's published ant settings (its training notebook), on the budget of the ant presets (1000 generations of 128 episodes).
env: {name: ant-trap}
algorithm: {name: ppo, num_envs: 4096, minibatch_size: 2048, unroll_length: 5, num_minibatches: 32, num_updates_per_batch: 4, discounting: 0.97, learning_rate: 0.0003, entropy_cost: 0.01, reward_scaling: 10, normalize_observations: true}
batch_size: 128
generations: 1000
