# A prior for the occupancy bins (issue 28, "beyond the paper" 3): bins spread uniformly over the squashed
# state-action cube (the paper's) against bins fitted by k-means to the state-action pairs of the first
# population's rollouts (descriptor.prior: first-population; fitted once, at the run's start, so that
# every descriptor of a run is over the same bins and the archive is never re-described).
# - uniform, first-population: Point-Maze at the authors' settings (pointmaze-authors-occupancy),
#   1000 generations, seeds 0-9;
# - walker-uniform, walker-first-population: a smoke-size Walker 2D (walker2d-smoke: 50-step episodes,
#   batch 32) with the occupancy descriptor (64 bins of the 23-dimensional cube, 64 Dirichlet niches),
#   iso-line, 100 generations, seeds 0-2.
# Seeds fixed before the runs. Effective bins: benchmarks/bin_prior.py. Results: docs/results/bin-prior.
name: bin-prior
output_dir: runs/studies/bin-prior
seeds: 0-9
methods:
  - {name: uniform, config: pointmaze-authors-occupancy, set: {generations: 1000}}
  - name: first-population
    config: pointmaze-authors-occupancy
    set: {generations: 1000, descriptor.prior: first-population}
  - name: walker-uniform
    config: walker2d-smoke
    seeds: 0-2
    set:
      generations: 100
      descriptor: {name: occupancy, bins: 64, samples: 5000}
      archive: {name: cvt, centroids: 64, generator: dirichlet}
      emitter: {name: iso-line}
  - name: walker-first-population
    config: walker2d-smoke
    seeds: 0-2
    set:
      generations: 100
      descriptor: {name: occupancy, bins: 64, samples: 5000, prior: first-population}
      archive: {name: cvt, centroids: 64, generator: dirichlet}
      emitter: {name: iso-line}
