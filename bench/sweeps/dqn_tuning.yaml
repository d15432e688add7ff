# SB3 DQN on the fuzzy learner's features, tuned for the peers protocol (`fuzzy_q bench peers`): the zoo's
# LunarLander-v2 entry (the grid point) and 11 random draws around it, 100k steps, one training seed, evaluated
# on 200 validation worlds from 9e6, disjoint from the protocol's held-out worlds (8e6).
# Run: fuzzy_q sweep bench/sweeps/dqn_tuning.yaml --out bench/results/dqn_tuning
base: {learner: dqn, observation: features, steps: 100000, eval_episodes: 200, eval_seed: 9000000}
grid: {learner: [dqn]}
samples:
  count: 11
  seed: 0
  params:
    hyper.learning_rate: {log_uniform: [0.0001, 0.002]}
    hyper.gamma: {choice: [0.95, 0.99]}
    hyper.target_update_interval: {choice: [500, 2000, 10000]}
    hyper.exploration_fraction: {choice: [0.1, 0.3, 0.5]}
    hyper.exploration_final_eps: {choice: [0.02, 0.05, 0.1]}
    hyper.batch_size: {choice: [32, 128]}
    hyper.net_arch: {choice: [[64, 64], [256, 256]]}
seeds: [10]
