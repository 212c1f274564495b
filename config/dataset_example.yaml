# A small labelled data set: gear-vib dataset config/dataset_example.yaml --out DIR
# (36 runs of 2 simulated seconds; about a minute on 2 cores). Layout: docs/datasets.md.
name: crack_severity_example
seed: 2026                      # of the random draws: the same spec gives the same files
formats: [h5]                   # per run: h5 (HDF5), bag (ROS 2 bag, MCAP), npz
dtype: float32                  # of the sensor channels in h5/npz (time_s, pinion_angle: float64)
channels: [pinion_x_accel, pinion_y_accel, gear_x_accel, gear_y_accel]
params:                         # every run (any parameter of `gear-vib params`)
  duration_s: 2.0
  noise_accel_mps2: 5.0         # m/s^2
grid:                           # every combination; 'a,b' pairs values
  crack_length_m,crack_depth_m,crack_depth_end_m:
    - [0.0, 0.0, 0.0]           # healthy
    - [0.004, 0.0005, 0.0]      # along the width (Eq. 19)
    - [0.010, 0.0010, 0.0]
    - [0.020, 0.0010, 0.0]      # through the width (Eq. 20)
    - [0.020, 0.0015, 0.0010]
    - [0.020, 0.0015, 0.0015]
  pinion_speed_rpm: [1500, 3000]
random:                         # draws per grid point, seeded
  draws: 3
  params:
    noise_seed: {integers: [0, 2147483647]}
    load_torque_nm: {uniform: [40.0, 80.0]}
    crack_angle_deg: {uniform: [40.0, 70.0]}
classes:                        # severity by crack area (depth integrated along the width)
  by: crack_area_m2
  edges: [0.0, 3.0e-6, 1.5e-5]
  names: [healthy, incipient, moderate, severe]
