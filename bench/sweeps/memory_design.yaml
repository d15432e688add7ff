# The memory design (progress deficit and follow side, fuzzy_q_ros/navigation/designs.py) at rank 2 on both, from scratch, on
# the same protocol as memory_baseline.yaml (docs/decisions/0025-memory-inputs.md).
# Run: fuzzy_q sweep bench/sweeps/memory_design.yaml --out bench/results/memory_inputs --workers 1
base: {learner: scratch, design_name: memory, ranks: [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 2, 2, 6], steps: 300000,
       eval_episodes: 500, eval_seed: 9000000,
       eval_worlds: [random6, obstacles10, cluttered, corridor]}
grid: {layout: [mixed, random]}
seeds: [0, 1]
