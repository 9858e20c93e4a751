# CVT-MAP-Elites with 10 snapshots of the state ("CVT-ME, Snapshots").
env: {name: point-maze}
policy: {name: mlp, hidden: [64, 64]}
descriptor: {name: snapshots, n: 10}
archive: {name: cvt, centroids: 1001, generator: kmeans, samples: 50000}
emitter: {name: iso-line, iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 128
generations: 3000
log_every: 100
