# A CPU-sized smoke run of MuJoCo Playground's CheetahRun (DM Control Suite; needs qdframe[playground]):
# MAP-Elites with the iso-line GA on the feet's contact proportions, short episodes, few generations.
env: {name: playground, task: CheetahRun, episode_length: 100}
policy: {name: mlp, hidden: [32, 32], init: lecun-uniform}
descriptor: {name: foot-contact}
archive: {name: cvt, centroids: 64, generator: kmeans, samples: 5000}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 32
generations: 10
log_every: 5
