# Training seeds 2 and 3 on the mix, the default design and the progress deficit alone at rank 3, on the protocol of
# memory_baseline.yaml (docs/decisions/0025-memory-inputs.md).
# Run: fuzzy_q sweep bench/sweeps/memory_more_seeds.yaml --out bench/results/memory_inputs --workers 1
base: {learner: scratch, layout: mixed, steps: 300000, eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor]}
points:
  - {design_name: memory, design.side: false, ranks: [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 3, 6]}
  - {}
seeds: [2, 3]
