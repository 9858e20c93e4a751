# MAP-Elites with the iso-line GA on QDax's hopper_uni: walker2d-uni-me's settings on this task.
base: walker2d-uni-me
env: {name: hopper-uni, episode_length: 100}
