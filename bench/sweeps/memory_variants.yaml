# The progress deficit's sets of the memory design, and the design without the follow side, trained on the mix with
# seed 0, on the protocol of memory_baseline.yaml (docs/decisions/0025-memory-inputs.md).
# Run: fuzzy_q sweep bench/sweeps/memory_variants.yaml --out bench/results/memory_inputs --workers 1
base: {learner: scratch, design_name: memory, layout: mixed, steps: 300000, eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor]}
grid: {design.progress_centres: [[0.0, 0.25, 1.0], [0.0, 1.0, 4.0]]}
seeds: [0]
