# Loop-closure evaluation: digit worlds only, each route ends back in the start area.
name: loop_closure
worlds: []
loop_closure_worlds: [maze1_digits, maze2_digits, maze3_digits, maze4_digits, maze5_digits, maze6_digits, maze7_digits, maze8_digits]
loop_closure_episodes: 2
loop_closure_steps: 512
