# Long-horizon global mapping (Table I style): 2,000-step episodes with 15 % noise.
# (dataset.laser.full_circle=true gives a 360-degree laser.)
name: long
worlds: [maze6, maze7, maze8]
loop_closure_worlds: [maze6_digits]
episodes_per_world: 2
steps: 2000
loop_closure_episodes: 1
loop_closure_steps: 2000
maps:
  window_stride: 0
  global_steps: [448, 1580]   # also store the world GT seen by these steps (Table I's t)
  global_every: 32            # ... and every 32 steps (the ESMN fine-tuning target: seen up to t)
