# A longer horizon for the compressed learner learned from Q̃ = 0 (scratch): γ 0.98 and 0.99 against the default
# 0.95 (about 20 steps, a corridor wall), 300k steps on the random layout, greedy on 500 validation worlds from 9e6 on
# that layout and on the named held-out worlds. The γ = 0.95 trials are those of bench/results/n_step (same ids).
# Run: fuzzy_q sweep bench/sweeps/horizon.yaml --out bench/results/horizon --workers 2
base: {steps: 300000, eval_episodes: 500, eval_seed: 9000000, layout: random, learner: scratch,
       eval_worlds: [obstacles10, cluttered, corridor]}
grid: {hyper.discount: [0.98, 0.99]}
seeds: [0, 1]
