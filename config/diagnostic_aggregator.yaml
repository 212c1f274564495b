# diagnostic_aggregator: one group per gearbox monitor (gearbox_1, gearbox_2).
#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file THIS_FILE
# Made by: gear-vib aggregator-config gearbox_1 gearbox_2
analyzers:
  ros__parameters:
    path: Gearboxes
    pub_rate: 1.0
    gearbox_1:
      type: diagnostic_aggregator/GenericAnalyzer
      path: gearbox_1
      startswith:
      - '/gearbox_1/monitor:'
      remove_prefix:
      - /gearbox_1/monitor
      expected:
      - '/gearbox_1/monitor: input'
      - '/gearbox_1/monitor: rms'
      - '/gearbox_1/monitor: kurtosis'
      - '/gearbox_1/monitor: crest_factor'
      - '/gearbox_1/monitor: residual_rms'
      - '/gearbox_1/monitor: residual_kurtosis'
      - '/gearbox_1/monitor: residual_crest_factor'
      - '/gearbox_1/monitor: fm0'
      - '/gearbox_1/monitor: fm4'
      - '/gearbox_1/monitor: na4'
      - '/gearbox_1/monitor: ser'
      - '/gearbox_1/monitor: sideband_h1'
      - '/gearbox_1/monitor: sideband_h2'
      - '/gearbox_1/monitor: sideband_h3'
      - '/gearbox_1/monitor: sideband_h4'
      timeout: 5.0
    gearbox_2:
      type: diagnostic_aggregator/GenericAnalyzer
      path: gearbox_2
      startswith:
      - '/gearbox_2/monitor:'
      remove_prefix:
      - /gearbox_2/monitor
      expected:
      - '/gearbox_2/monitor: input'
      - '/gearbox_2/monitor: rms'
      - '/gearbox_2/monitor: kurtosis'
      - '/gearbox_2/monitor: crest_factor'
      - '/gearbox_2/monitor: residual_rms'
      - '/gearbox_2/monitor: residual_kurtosis'
      - '/gearbox_2/monitor: residual_crest_factor'
      - '/gearbox_2/monitor: fm0'
      - '/gearbox_2/monitor: fm4'
      - '/gearbox_2/monitor: na4'
      - '/gearbox_2/monitor: ser'
      - '/gearbox_2/monitor: sideband_h1'
      - '/gearbox_2/monitor: sideband_h2'
      - '/gearbox_2/monitor: sideband_h3'
      - '/gearbox_2/monitor: sideband_h4'
      timeout: 5.0
