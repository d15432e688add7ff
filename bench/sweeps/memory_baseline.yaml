# The default design learned from scratch (the compressed default learner), trained on the random layout or on the
# mix, 300k steps, training seeds 0 and 1; greedy evaluation on 500 validation worlds from 9e6 of the training layout
# and of every named evaluation world (docs/decisions/0025-memory-inputs.md).
# Run: fuzzy_q sweep bench/sweeps/memory_baseline.yaml --out bench/results/memory_inputs --workers 1
base: {learner: scratch, steps: 300000, eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor]}
grid: {layout: [mixed, random]}
seeds: [0, 1]
