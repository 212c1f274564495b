# gear_vib_sim parameters: the paper's defaults (Chen & Shao 2011, Tables 2 and 4).
# A ROS 2 parameter file: `ros2 run gear_vib_sim simulator --ros-args --params-file THIS`
# and `gear-vib stiffness --params-file THIS` read the same file. SI units unless the name
# says otherwise (_deg, _rpm, _hz). Ranges and descriptions: README and params.py.
/**:
  ros__parameters:
    # Gear pair (paper Table 2; bores, fillet: our choice, see README)
    pinion_teeth: 30  # 1
    gear_teeth: 25  # 1
    module_m: 0.002  # m
    face_width_m: 0.02  # m
    pressure_angle_deg: 20.0  # deg
    addendum_coeff: 1.0  # 1
    dedendum_coeff: 1.25  # 1
    youngs_modulus_pa: 2.0e+11  # Pa
    poisson_ratio: 0.3  # 1
    pinion_bore_radius_m: 0.0076  # m
    gear_bore_radius_m: 0.0065  # m
    root_fillet_radius_coeff: 0.0  # 1
    fillet_foundation_theta_f: flank  # flank or rack
    stiffness_model: analytical  # analytical or fem_calibrated (docs/fem.md)
    # Crack in one pinion tooth (Eqs. 7-9, 19-20); all zero = healthy
    crack_depth_m: 0.0  # m
    crack_depth_end_m: 0.0  # m
    crack_length_m: 0.0  # m
    crack_angle_deg: 60.0  # deg
    crack_start_height_m: 0.0  # m
    cracked_tooth: 0  # 1
    # Operating point
    pinion_speed_rpm: 2000.0  # rpm
    load_torque_nm: 60.0  # N m
    speed_profile: []  # [s, rpm, ...]: empty = the constant pinion_speed_rpm
    # Dynamic model (paper Table 4)
    pinion_inertia_kgm2: 0.0002  # kg m^2
    gear_inertia_kgm2: 9.6e-05  # kg m^2
    pinion_mass_kg: 0.4439  # kg
    gear_mass_kg: 0.3083  # kg
    pinion_bearing_stiffness_n_per_m: 6.56e+08  # N/m
    gear_bearing_stiffness_n_per_m: 6.56e+08  # N/m
    pinion_bearing_damping_ns_per_m: 1800.0  # N s/m
    gear_bearing_damping_ns_per_m: 1800.0  # N s/m
    mesh_damping_ns_per_m: 67.0  # N s/m
    friction_coeff: 0.06  # 1
    drive_bandwidth_hz: 5.0  # Hz
    # Output and measurement noise
    sample_rate_hz: 51200.0  # Hz
    noise_accel_mps2: 0.0  # m/s^2
    noise_disp_m: 0.0  # m
    noise_seed: 0  # 1
    anti_alias_cutoff_hz: 20480.0  # Hz
