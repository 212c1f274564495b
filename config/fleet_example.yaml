# A fleet of gearboxes, each a simulator and a monitor in its own namespace.
#   gear-vib fleet config/fleet_example.yaml [--watch]
#   ros2 launch gear_vib_sim fleet.launch.py fleet:=config/fleet_example.yaml
# 'defaults' apply to every gearbox; a gearbox's own 'simulator' / 'monitor' sections
# override them name by name.  Parameter names and units as in gear_pair.yaml,
# simulator.yaml and monitor.yaml (nested maps are dotted names).  Every entry is checked
# before anything starts; an error names the gearbox and the parameter.
processes: 0          # packed processes, each running several gearboxes (0: one per core)
defaults:
  simulator:
    channels: ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel', 'gear_y_accel']
    noise_accel_mps2: 20.0  # m/s^2
  monitor:
    channel: 'pinion_y_accel'
    ser_harmonic: 12   # 1 (SER on the largest mesh line of pinion_y_accel, docs/monitor.md)
gearboxes:
  - name: gearbox_1    # healthy
    simulator:
      noise_seed: 1
  - name: gearbox_2    # a crack along 60 % of the face width
    simulator:
      noise_seed: 2
      crack_depth_m: 1.5e-3  # m
      crack_length_m: 0.012  # m
  - name: gearbox_3    # another operating point, a crack through the width
    simulator:
      noise_seed: 3
      pinion_speed_rpm: 1500.0  # rpm
      load_torque_nm: 40.0  # N m
      crack_depth_m: 1.5e-3  # m
      crack_depth_end_m: 1.5e-3  # m
      crack_length_m: 0.02  # m
    monitor:
      alarms:
        fm4: {warn: 1.3, error: 1.8}
  - name: gearbox_4    # a crack that grows along the width, then in depth
    simulator:
      noise_seed: 4
      crack_depth_m: 1.5e-3  # m
      crack_length_m: 0.002  # m
      crack_growth_rate_mps: 1.0e-4  # m/s
      crack_depth_growth_rate_mps: 2.0e-5  # m/s
      crack_growth_step_s: 2.0  # s
  - name: gearbox_5    # another gear pair, healthy
    namespace: /line_b/gearbox_5
    simulator:
      noise_seed: 5
      pinion_teeth: 35
      gear_teeth: 28
