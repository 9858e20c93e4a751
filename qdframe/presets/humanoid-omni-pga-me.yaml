# PGA-MAP-Elites on QDax's humanoid_omni: walker2d-uni-pga-me's settings on this task, with the final x-y position as descriptor.
base: walker2d-uni-pga-me
env: {name: humanoid-omni, episode_length: 250}
descriptor: {name: last-position}
