# CMA-MAE on the 100-d sphere, as pyribs' tutorial and the CMA-MAE paper set it up: 15 CMA-ES
# instances of 36 offspring (one generation = one iteration of all of them), sigma0 0.5, improvement
# ranking, mu selection, basic restarts, a 100 x 100 grid with learning rate 0.01 and threshold_min 0,
# the result archive kept apart (the threshold archive's elites).
env: {name: sphere, dimension: 100}
policy: {name: vector, init: centre}
scorer: {name: function}
descriptor: {name: measures}
archive:
  name: threshold
  niches: {name: grid, cells: [100, 100]}
  learning_rate: 0.01
  threshold_min: 0.0
emitter: {name: cma-es, instances: 15, sigma0: 0.5, ranking: improvement, selection: mu, restart: basic}
batch_size: 540
generations: 10000
log_every: 500
