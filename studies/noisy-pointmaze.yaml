# Occupancy over K pooled rollouts in a noisy task (issue 28, "beyond the paper" 1): Point-Maze as its
# authors ran it (pointmaze-authors-*: random starts, iso-line 0.05 / 0.1, 1001 Dirichlet or CVT niches)
# with Gaussian action noise of scale 0.1 (benchmarks/noise_scale.py: one rollout's final position then
# spreads by 0.19 around the policy's mean, and 89% of single rollouts end outside the mean's niche).
# - occupancy-k1, custom-k1: one rollout per evaluation, 1000 generations;
# - occupancy-k4, custom-k4: four rollouts pooled (occupancy) or averaged (last position, fitness),
#   the same 1000 generations: four times the episodes;
# - occupancy-k4-episodes, custom-k4-episodes: four rollouts, 250 generations: the K = 1 runs' episodes.
# After the study: qdframe reevaluate runs/studies/noisy-pointmaze (32 single-rollout passes per elite),
# then qdframe report. Seeds 0-9, fixed before the runs. Results: docs/results/noisy-pointmaze.
name: noisy-pointmaze
output_dir: runs/studies/noisy-pointmaze
seeds: 0-9
methods:
  - {name: occupancy-k1, config: pointmaze-authors-occupancy, set: {generations: 1000, scorer.action_noise: 0.1}}
  - name: occupancy-k4
    config: pointmaze-authors-occupancy
    set: {generations: 1000, scorer.action_noise: 0.1, scorer.repeats: 4}
  - name: occupancy-k4-episodes
    config: pointmaze-authors-occupancy
    set: {generations: 250, scorer.action_noise: 0.1, scorer.repeats: 4}
  - {name: custom-k1, config: pointmaze-authors-custom, set: {generations: 1000, scorer.action_noise: 0.1}}
  - name: custom-k4
    config: pointmaze-authors-custom
    set: {generations: 1000, scorer.action_noise: 0.1, scorer.repeats: 4}
  - name: custom-k4-episodes
    config: pointmaze-authors-custom
    set: {generations: 250, scorer.action_noise: 0.1, scorer.repeats: 4}
