# sim_node: the pybullet navigation world. Load with `--ros-args --params-file config/sim_node.yaml`.
# Every WorldConfig field (sim_node/world.py) under the same name and type: write floats with a decimal point.
sim_node:
  ros__parameters:
    mode: lockstep                 # lockstep: one step per /cmd_vel; realtime: a timer every control_period
    topics: fuzzy_q                # fuzzy_q: the project's topics | standard (realtime): /scan, /odom, /clock, /cmd_vel
    stamped: false                 # topics standard: /cmd_vel is TwistStamped instead of Twist
    real_time_factor: 1.0          # realtime: sim seconds per wall second
    pose_every_n_steps: 5          # /fuzzy_q/pose and /fuzzy_q/scan_sampled (monitor) every N steps and at episode ends
    arena_size: 8.0                # m, inner side of the square walled arena
    layout: random                 # random | cluttered | corridor | empty
    obstacle_count: 6              # obstacles of the random layout (redrawn every episode)
    obstacle_size_min: 0.3         # m, cylinder radius / box half side, lower bound
    obstacle_size_max: 0.7         # m, upper bound
    box_fraction: 0.5              # probability that a random obstacle is a box
    min_gap: 0.5                   # m, least gap between obstacles (bounding circles) and walls; > robot diameter
    clearance: 0.3                 # m, free space around the robot at start and goal
    min_start_goal_distance: 3.0   # m
    random_start_yaw: true         # start heading uniform in [-pi, pi) (else 0)
    robot: omni                    # omni: (vx, vy) is the velocity | diff_drive: unicycle (vx along the heading, wz); fuzzy_q train --robot sets its preset
    robot_radius: 0.2              # m
    control_period: 0.1            # s per step; stamps are step_counter * control_period
    max_speed: 2.5                 # m/s, faster commands are scaled down (counted as clamped)
    max_yaw_rate: 3.141592653589793  # rad/s
    goal_radius: 0.3               # m
    step_limit: 200                # steps, then the episode is truncated (timeout)
    num_rays: 16                   # K direction-distance rays at -pi + 2 pi i / K (robot frame)
    ray_range: 4.0                 # m, /scan range_max
    ray_range_min: 0.0             # m, /scan range_min; a nearer return is -inf on /scan (REP 117)
    ray_noise_std: 0.0             # m, Gaussian noise on returns (seeded)
    reward_goal: 1.0
    reward_collision: -1.0
    progress_weight: 0.1           # shaping of other steps: progress_weight * progress (m) - step_cost
    step_cost: 0.002
    sweep_spacing: 0.1             # m, collision tests along a step's path
    seed: 0                        # seed of the episode seed sequence
