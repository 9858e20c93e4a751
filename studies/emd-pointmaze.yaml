# Earth mover's niching (issue 28, "beyond the paper" 2): the occupancy descriptor's double CVT at the
# authors' Point-Maze settings (pointmaze-authors-occupancy: 501 bins, 1001 Dirichlet centroids, iso-line
# 0.05 / 0.1, random starts), its archive's niches found by the Euclidean distance (the paper's) or by the
# sliced earth mover's distance over the bins (archive.distance: sliced-wasserstein, 4 directions: on this
# task's histograms it picks the exact nearest centroid as often as 8 directions do, at half the cost;
# benchmarks/earth_movers.py). 500 generations, seeds 0-9, fixed before the runs (the study first ran at
# 1000 generations: at about 0.66 s per seed and generation, beside two other studies on this CPU, its
# ten seeds needed two hours; it was stopped at generation 100, before any result was read, and restarted).
# Results: docs/results/emd-pointmaze and docs/results/beyond-the-paper.md.
name: emd-pointmaze
output_dir: runs/studies/emd-pointmaze
seeds: 0-9
methods:
  - {name: euclidean, config: pointmaze-authors-occupancy, set: {generations: 500}}
  - name: earth-movers
    config: pointmaze-authors-occupancy
    set: {generations: 500, archive.distance: sliced-wasserstein, archive.directions: 4}
