# The paper's setting (Sec. IV): 64x64 frames, 32x32 local maps over 7.68 m, 32-step accumulation, 15 % noise;
# longer episodes and more of them per maze.
name: paper
worlds: [maze1, maze2, maze3, maze4, maze5, maze6, maze7, maze8, indoor1, indoor2, indoor3, indoor4, indoor5, indoor6]
loop_closure_worlds: [maze1_digits, maze2_digits, maze6_digits, maze7_digits, maze8_digits]
episodes_per_world: 8
steps: 1024
loop_closure_episodes: 2
loop_closure_steps: 512
maps:
  preset: paper
  window_stride: 10        # the authors' windows start every 10 frames
