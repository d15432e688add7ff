# policy_node: a trained checkpoint driving a robot from /scan, /odom and /goal_pose (docs/deploy.md).
# Load with `--ros-args --params-file config/policy_node.yaml -p checkpoint:=runs/latest/checkpoint.npz`.
policy_node:
  ros__parameters:
    policy: "learned"             # learned (greedy on checkpoint) | straight (head for the goal: checks the plumbing)
    checkpoint: ""                # the trained checkpoint (full or reduced); required by the learned policy
    drive: "omni"                 # the robot the checkpoint was trained for: omni: (vx, vy) in base_link | diff_drive: (v, w), turn-then-drive
    state_design: "checkpoint"    # checkpoint: the sets below come from the checkpoint | parameters: given here, checked against it
    stamped: false                # /cmd_vel as TwistStamped (diff_drive_controller on Jazzy) instead of Twist
    trigger: "timer"              # timer: decide every control_period | scan: decide on every received scan
    control_period: 0.1           # s on the node clock (sim time under use_sim_time)
    input_timeout: 0.5            # s: a scan or odometry older than this stops the robot
    goal_tolerance: 0.3           # m: the goal is reached within this distance
    max_linear_speed: 2.5         # m/s: speed of every action, and the clamp (TurtleBot3 Burger: 0.22)
    max_angular_speed: 3.141592653589793  # rad/s: yaw-rate clamp (TurtleBot3 Burger: 2.84)
    unseen_clearance: 0.0         # m: clearance of a sector no measured beam covers (0: treated as blocked)
    scan_yaw: 0.0                 # rad: yaw of the scan frame in base_link
    odom_frame: "odom"            # header.frame_id that /odom and /goal_pose must carry
    robot_frame: "base_link"      # header.frame_id of a TwistStamped command
    latency_window: 1000          # decisions of the decision-latency percentiles on /diagnostics
    sectors: 8                    # the state design's sets (state_design: parameters); a value away from its default must match the checkpoint's
    clearance_centres: [0.0, 0.4, 1.5]
    distance_centres: [0.0, 0.3, 1.0, 3.0]
    memory: true
    memory_centres: [-3.141592653589793, -1.5707963267948966, 0.0, 1.5707963267948966, 3.141592653589793]
    progress: false
    progress_centres: [0.0, 0.5, 2.0]
    side: false
    side_centres: [-1.0, 0.0, 1.0]
    actions: 16
    robot_radius: 0.2             # m, subtracted from the ranges (TurtleBot3 Burger: 0.105)
