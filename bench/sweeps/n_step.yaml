# Multi-step returns (docs/decisions/0026-multi-step-returns.md): n-step targets for the compressed learner learned
# from Q̃ = 0 (scratch) and for the full rule base, 300k steps on the random layout, greedy on 500 validation worlds
# from 9e6 on that layout and on the named held-out worlds.
# Run: fuzzy_q sweep bench/sweeps/n_step.yaml --out bench/results/n_step --workers 1
# bench/results/n_step holds the trials of the decision's table; the rest of the grid runs when the sweep is rerun.
base: {steps: 300000, eval_episodes: 500, eval_seed: 9000000, layout: random,
       eval_worlds: [obstacles10, cluttered, corridor]}
grid: {learner: [scratch, full], hyper.n_step: [1, 2, 3, 5]}
seeds: [0, 1, 2, 3]
