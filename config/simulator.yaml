# Parameters of the simulator node itself (the model's are in gear_pair.yaml).
#   ros2 run gear_vib_sim simulator --ros-args --params-file config/gear_pair.yaml \
#       --params-file config/simulator.yaml
/**/simulator:
  ros__parameters:
    publish_period_s: 0.02  # s
    channels: ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel', 'gear_y_accel', 'pinion_x_disp', 'pinion_y_disp', 'gear_x_disp', 'gear_y_disp']  # -
    reliable: false  # -
    real_time_factor: 1.0  # 1
    produce_ahead_s: 0.1  # s
    fault_state_period_s: 1.0  # s
    crack_growth_rate_mps: 0.0  # m/s
    crack_depth_growth_rate_mps: 0.0  # m/s
    crack_growth_step_s: 0.5  # s
    build_memory_mb: 512.0  # MB
    build_time_s: 4.0  # s
    required_mesh_harmonics: 4  # 1
