trails: 200
seed0: 0
speeds_m_s:
- 0.6
- 1.0
filters:
- none
- paper
perceptions:
- model
fault_rate: 0.2
fault_duration_s:
- 0.0
- 0.5
model_path: null
loop:
  run_length_m: 40.0
  speed_m_s: 0.6
  perception_hz: 4.0
  latency_s: 0.1
  dt_s: 0.02
  perception: oracle
  render_width_px: 160
  render_height_px: 120
  on_trail_tolerance_m: 0.05
  watchdog_s: 0.5
  stuck_window_s: 10.0
  stuck_min_progress_m: 0.3
  timeout_factor: 3.0
scene:
  domain: garden
  resolution_m_px: 0.025
  margin_m: 10.0
  max_raster_px: 16000000
  occluders: true
  occluder_density_per_m: 0.35
  occluder_clearance_m: 0.15
  background_trees_per_100m2: 1.0
  backdrop: true
  shadows: true
  shadow_rate_per_m: 0.12
  shadow_strength: 0.55
  trail_coloured_grass: true
  grass_patch_rate_per_m: 0.06
  lighting_variation: 0.5
  haze_distance_m: 60.0
  road_width_m: 7.0
  sidewalk_width_m: 2.5
  car_density_per_m: 0.08
navigation:
  camera:
    width_px: 640
    height_px: 480
    hfov_deg: 69.0
    fx_px: null
    fy_px: null
    cx_px: null
    cy_px: null
    height_m: 0.3
    pitch_deg: 20.0
    roll_deg: 0.0
    forward_offset_m: 0.2
  geometry:
    downsample_width_px: 160
    row_step_px: 2
    min_run_width_px: 2
    join_tolerance_px: 1
    max_edge_jump_frac: 0.35
    min_rows: 5
    max_range_m: 4.0
    fit_order: 2
    border_weight: 0.3
    inconsistent_weight: 0.3
    reconstructed_weight: 0.7
    fallback_width_m: 1.0
    width_memory_weight: 0.3
    near_m: 1.0
    far_m: 2.5
    start_search_fraction: 0.25
    expected_rows_fraction: 0.5
  filter:
    kind: improved
    geometry_space: metric
    pixel_offset_scale_m: 0.5
    paper:
      poly_order: 2
      w_new: 0.7
      yaw_w_new: 0.7
      history: 3
      sigma_yaw_rad: 0.5
      sigma_offset_m: 0.4
      sigma_offset_px: 24.0
      min_weight: 0.3
      max_hold_s: 1.0
    improved:
      sigma_offset_m: 0.05
      sigma_heading_rad: 0.05
      sigma_curvature_1_m: 0.15
      process_offset_m_per_sqrt_m: 0.03
      process_heading_rad_per_sqrt_m: 0.04
      process_curvature_1_m_per_sqrt_m: 0.08
      process_per_sqrt_s: 0.02
      gate_chi2: 11.34
      max_rejections: 3
      use_confidence: true
      latency_s: 0.0
      max_coast_s: 1.5
      robust_update: false
      edge_hypotheses: true
      edge_sigma_scale: 1.5
      width_memory: 0.3
      rival_votes: true
      curvature_prior_1_m: 0.5
  controller:
    speed_m_s: 0.6
    k_lateral_1_s: 0.8
    k_heading_1_s: 1.8
    k_offset_yaw_1_ms: 0.3
    curvature_feedforward: 1.0
    heading_lookahead_m: 0.8
    max_lateral_m_s: 0.35
    max_yaw_rate_rad_s: 1.2
    max_forward_accel_m_s2: 1.0
    max_lateral_accel_cmd_m_s2: 2.0
    max_yaw_accel_rad_s2: 4.0
    max_lateral_per_forward: 0.5
    max_lateral_accel_m_s2: 0.6
    min_speed_fraction: 0.3
    min_confidence: 0.3
    lost_slow_fraction: 0.3
    lost_stop_after_s: 1.5
    lost_yaw_decay_s: 0.5
    nominal_period_s: 0.25
robot:
  lag_s: 0.15
  noise_v_m_s: 0.02
  noise_yaw_rate_rad_s: 0.04
  noise_corr_s: 0.25
  length_m: 0.4
  width_m: 0.25
workers: 0
