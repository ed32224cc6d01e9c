# The default: small and fast (about a minute on 2 cores). Mazes 1-8 and two office floors (split by world,
# sim/presets.py: maze1-4 + indoor1 train, maze5 val, maze6-8 + indoor5 test), two 256-step episodes each, plus two
# loop-closure digit worlds (one train, one test) whose routes end back at the start.
name: quick
worlds: [maze1, maze2, maze3, maze4, maze5, maze6, maze7, maze8, indoor1, indoor5]
loop_closure_worlds: [maze2_digits, maze6_digits]
episodes_per_world: 2
steps: 256
loop_closure_episodes: 1
loop_closure_steps: 512
