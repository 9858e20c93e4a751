# DCRL-MAP-Elites on QDax's walker2d_uni at the settings of QDax 0.5.0's examples/dcrlme.ipynb:
# 250-step episodes from a fresh reset per evaluation, 128x128 tanh policies, batch 256 (64 policy
# gradient, 64 actor injection), a CVT of 1024 niches, 200 generations. The critic learns the
# rewards shifted by the task's QDax offset and clipped at 0, as QDax's example wraps its task;
# the archive keeps the task's own fitness.
env: {name: walker2d-uni, episode_length: 250}
policy: {name: mlp, hidden: [128, 128], init: lecun-uniform}
scorer: {random_starts: true}
descriptor: {name: foot-contact}
archive: {name: cvt, centroids: 1024, generator: kmeans, samples: 50000}
emitter:
  name: dcrl-me
  proportion_pg: 0.25
  proportion_ai: 0.25
  lengthscale: 0.1
  reward_offset: 1.413
  td3: {critic_hidden: [256, 256], transitions_batch: 256, critic_training_steps: 3000, pg_training_steps: 150, greedy_learning_rate: 3.0e-4, policy_learning_rate: 5.0e-3}
  iso_line: {iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 256
generations: 200
log_every: 10
