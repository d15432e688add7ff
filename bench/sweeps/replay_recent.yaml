# Replay from the recent past only (docs/decisions/0026-multi-step-returns.md, after decision 0024): the compressed
# learner from Q̃ = 0 replaying one transition per step from a buffer of the last 1,000 (about 40 episodes), on the
# protocol of n_step.yaml.
# Run: fuzzy_q sweep bench/sweeps/replay_recent.yaml --out bench/results/replay_recent --workers 1
base: {learner: scratch, steps: 300000, eval_episodes: 500, eval_seed: 9000000, layout: random,
       eval_worlds: [obstacles10, cluttered, corridor]}
grid: {hyper.replay_ratio: [1], hyper.replay_capacity: [1000]}
seeds: [0, 1]
