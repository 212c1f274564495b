# Parameters of the monitor node (defaults; the node declares the same without this file).
#   ros2 run gear_vib_sim monitor --ros-args --params-file config/monitor.yaml
#   gear-vib monitor --ros-args -r __ns:=/gearbox_1 --params-file config/monitor.yaml
# Alarm limits: mode absolute = values of the indicator; factor = multiples of the
# baseline median; sigma = robust standard deviations (1.4826 MAD) above the median.
/**/monitor:
  ros__parameters:
    pinion_teeth: 30  # 1
    gear_teeth: 25  # 1
    channel: 'pinion_y_accel'  # -
    watched_gear: 'pinion'  # -
    window_revs: 10  # 1
    update_revs: 5  # 1
    points_per_rev: 2048  # 1
    harmonics: [1, 2, 3, 4]  # -
    ser_harmonic: 1  # 1 (mesh harmonic of the SER; 12 shows a crack best on pinion_y_accel)
    tsa_angle: 'once_per_rev'  # -
    n_sidebands: 6  # 1
    n_shaft_orders: 2  # 1
    baseline_revs: 100  # 1
    stale_after_s: 2.0  # s
    diagnostics_period_s: 1.0  # s
    bad_input_hold_s: 5.0  # s
    max_loss_fraction: 0.01  # 1
    loss_window_s: 10.0  # s
    min_speed_rpm: 30.0  # rpm
    hardware_id: ''  # -
    diagnostic_updater:
      use_fqn: true  # status names '/<namespace>/monitor: <check>'
    alarms:
      rms:  # RMS of the raw signal over the window
        mode: 'factor'
        warn: 1.25
        error: 1.6
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      kurtosis:  # kurtosis of the raw signal over the window
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      crest_factor:  # crest factor of the raw signal over the window
        mode: 'factor'
        warn: 1.15
        error: 1.3
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      residual_rms:  # RMS of the TSA residual
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      residual_kurtosis:  # kurtosis of the TSA residual
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      residual_crest_factor:  # crest factor of the TSA residual
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      fm0:  # FM0 of the TSA
        mode: 'factor'
        warn: 1.15
        error: 1.3
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      fm4:  # FM4 (kurtosis of the TSA difference signal)
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      na4:  # NA4 of the TSA residual (run history)
        mode: 'factor'
        warn: 2.0
        error: 4.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      ser:  # Sideband Energy Ratio of mesh harmonic ser_harmonic
        mode: 'factor'
        warn: 1.5
        error: 2.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
      sidebands:  # sum of the 2 n sideband amplitudes of each mesh harmonic (one check per harmonic, sideband_h<h>)
        mode: 'factor'
        warn: 2.0
        error: 4.0
        deadband_fraction: 0.05  # 1
        hold_s: 3.0  # s
