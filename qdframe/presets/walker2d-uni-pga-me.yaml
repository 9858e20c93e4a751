# PGA-MAP-Elites on QDax's walker2d_uni at the settings of QDax 0.5.0's examples/pgame.ipynb:
# 250-step episodes from a fresh reset per evaluation, 256x256 tanh policies and critic, batch 100
# (half policy gradient), a CVT of 1024 niches, 1000 generations; TD3 at its defaults, QDax's.
env: {name: walker2d-uni, episode_length: 250}
policy: {name: mlp, hidden: [256, 256], init: lecun-uniform}
scorer: {random_starts: true}
descriptor: {name: foot-contact}
archive: {name: cvt, centroids: 1024, generator: kmeans, samples: 50000}
emitter: {name: pga-me, proportion_pg: 0.5, td3: {critic_hidden: [256, 256]}, iso_line: {iso_sigma: 0.005, line_sigma: 0.05}}
batch_size: 100
generations: 1000
log_every: 10
