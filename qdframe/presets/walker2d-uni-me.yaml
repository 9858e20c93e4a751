# MAP-Elites with the iso-line GA on QDax's walker2d_uni (the feet-contact proportions), at the
# settings of QDax 0.5.0's examples/mapelites.ipynb: 100-step episodes from a fresh reset per
# evaluation, 64x64 tanh policies, batch 100, a CVT of 1024 niches, 1000 generations.
env: {name: walker2d-uni, episode_length: 100}
policy: {name: mlp, hidden: [64, 64], init: lecun-uniform}
scorer: {random_starts: true}
descriptor: {name: foot-contact}
archive: {name: cvt, centroids: 1024, generator: kmeans, samples: 50000}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 100
generations: 1000
log_every: 10
