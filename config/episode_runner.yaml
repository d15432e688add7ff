# episode_runner: chosen episodes of the realtime sim on the standard topics, counted as success / collision /
# timeout (docs/deploy.md). Load with `--ros-args --params-file config/episode_runner.yaml`.
episode_runner:
  ros__parameters:
    first_seed: 1000000           # episode i runs on seed first_seed + i (the seeds of fuzzy_q eval)
    episodes: 50                  # episodes to run
    goal_subscribers: 2           # matched /goal_pose subscriptions to wait for (the sim and the driver)
    stall_timeout: 30.0           # s of wall time without a status of the current episode: the run is stalled
    odom_frame: "odom"            # header.frame_id of the goals: the sim's odometry frame
