# A CPU-sized smoke run of Ant-Maze (no jump): short episodes, small networks, few generations; its time is mostly compiling, which a rerun with the compile cache skips.
env: {name: ant-maze-nojump, episode_length: 50}
policy: {name: mlp, hidden: [32, 32], init: lecun-uniform}
descriptor: {name: last-position}
archive: {name: cvt, centroids: 64, generator: kmeans, samples: 5000}
emitter:
  name: pga-me
  proportion_pg: 0.5
  td3: {critic_hidden: [32, 32], replay_size: 100000, critic_training_steps: 20, pg_training_steps: 10}
  iso_line: {iso_sigma: 0.005, line_sigma: 0.05}
batch_size: 32
generations: 10
log_every: 5
