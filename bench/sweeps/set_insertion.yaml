# The default design learned from scratch with set insertion at fixed ranks (the refine step every N episodes,
# within a stored-parameter budget), random layout, 300k steps, training seeds 0-3; greedy evaluation on 500
# validation worlds from 9e6 of every named evaluation world (docs/decisions/0027-set-insertion.md). The fixed
# default design beside it: the same with refine_every_episodes 0 (seeds 0 and 1: the layout-random trials of
# memory_baseline.yaml, the same trials).
# The other settings measured: refine_every_episodes 500 and 250 (max_parameters 250000 and 315000).
# Run: fuzzy_q sweep bench/sweeps/set_insertion.yaml --out bench/results/set_insertion --workers 1
base: {learner: scratch, steps: 300000, eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor],
       refine_every_episodes: 3000, max_parameters: 250000}
seeds: [0, 1, 2, 3]
