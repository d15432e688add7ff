# Variants of the memory design trained on the mix with seed 0, on the protocol of memory_baseline.yaml
# (docs/decisions/0025-memory-inputs.md): the progress deficit and the follow side at full rank 3 (at rank 2 their
# polynomial bases tie the value at deficit 0 / no side to the others'), and each of them alone at rank 3.
# Run: fuzzy_q sweep bench/sweeps/memory_variants.yaml --out bench/results/memory_inputs --workers 1
base: {learner: scratch, design_name: memory, layout: mixed, steps: 300000, eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor]}
points:
  - {ranks: [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 3, 3, 6]}
  - {design.side: false, ranks: [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 3, 6]}
  - {design.progress: false, ranks: [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 3, 6]}
seeds: [0]
