# learner_node: fuzzy Q-learning on the sim's topics. Load with `--ros-args --params-file config/learner_node.yaml`.
learner_node:
  ros__parameters:
    mode: "train"                        # train (eq. 7, epsilon-greedy) | eval (greedy, no learning)
    rule_base: "full"                    # full | reduced (HOSVD of the full one with reduction_ranks, or a reduced checkpoint) | reduced_adaptive
    # Not set here: reduction_ranks, growth_threshold, step_size, step_size_schedule, step_size_exponent and
    # step_size_horizon take the recipe of rule_base on the design (docs/nodes.md, "Recipes"); add one to override it.
    reduce_after_steps: 0                # reduced_adaptive: full learning for this many steps, then HOSVD to reduction_ranks
    max_ranks: [0]                       # reduced_adaptive: per-mode rank caps ([0] = the mode sizes)
    max_parameters: 500000               # reduced_adaptive with growth_threshold > 0: stored-size budget for rank growth (0 = none)
    residual_sketch: 32                  # reduced_adaptive: width of the residual sketches that decide growth (0 = exact accumulators)
    refine_every_episodes: 0             # reduced_adaptive: refine step (new set where the residual is largest) every N episodes (0 = never)
    checkpoint_in: ""                    # resume from this checkpoint ("" = fresh rule base); required in eval mode
    checkpoint_out: "fuzzy_q_checkpoint.npz"  # written every checkpoint_every_episodes and at shutdown (train mode; "" = never)
    checkpoint_every_episodes: 1000      # 0 = only at shutdown
    checkpoint_every_seconds: 30.0       # also at the first episode end this many seconds after the last checkpoint; 0 = off
    reduce_every_episodes: 1000          # HOSVD + /fuzzy_q/singular_values + /fuzzy_q/reduction every N episodes (0 = never)
    num_rays: 16                         # expected /scan beams; other lengths are rejected
    pairing_window: 8                    # incomplete steps kept while waiting for their other messages
    latency_window: 1000                 # steps of the decision-latency percentiles on /diagnostics
    rolling_window: 200                  # episodes of the rolling rates on /fuzzy_q/episode
    episode_subscribers: 0               # hold the first command until /fuzzy_q/episode has this many subscriptions (fuzzy_q train: 2)
    max_steps: 0                         # stop commanding at the first episode end after this many transitions (0 = never)
    max_episodes: 0                      # stop commanding after this many episodes (0 = never)
    max_seconds: 0.0                     # stop commanding at the first episode end after this much wall time since the first command (0.0 = never)
    # state design (fuzzy_q_ros/navigation/state.py); must match checkpoint_in
    sectors: 8                           # goal-aligned clearance sectors
    clearance_centres: [0.0, 0.4, 1.5]   # m
    distance_centres: [0.0, 0.3, 1.0, 3.0]  # m
    memory: true                         # previous heading relative to the goal bearing as a state dimension
    memory_centres: [-3.141592653589793, -1.5707963267948966, 0.0, 1.5707963267948966, 3.141592653589793]
    progress: false                      # progress deficit (goal distance minus the episode's best) as a state dimension
    progress_centres: [0.0, 0.5, 2.0]    # m
    side: false                          # follow side (-1 right, 0 none, +1 left) as a state dimension
    side_centres: [-1.0, 0.0, 1.0]
    actions: 16                          # goal-relative headings
    robot_radius: 0.2                    # m, subtracted from the ranges
    max_speed: 2.5                       # m/s of every action
    robot: "omni"                        # omni: headings translate | diff_drive: turn-then-drive, memory = the heading still to turn to
    max_yaw_rate: 3.141592653589793      # rad/s, diff_drive: yaw-rate limit of a command
    control_period: 0.1                  # s, diff_drive: a command turns onto its heading over this period
    # fuzzy Q-learning (FQLConfig)
    discount: 0.95
    exploration: "epsilon"               # epsilon | boltzmann
    epsilon_start: 0.3
    epsilon_end: 0.02
    epsilon_decay_steps: 150000          # linear decay over half of the default 300k-step run
    temperature: 0.05
    trace_decay: 0.0
    trace_cutoff: 0.01
    seed: 0                              # exploration seed
    replay_ratio: 0                      # transitions replayed from the buffer after each learning step (0 = no replay)
    replay_capacity: 100000              # transitions the replay buffer holds (the newest)
    n_step: 1                            # n of the multi-step target (1 = eq. 7's one-step target)
