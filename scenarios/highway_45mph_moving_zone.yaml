# rsb scenario generate: 20 barrels close the right lane at 45 mph at full size: merging taper and tangent; the lead drives the shoulder and drops each barrel beside its target; a moving work zone of 30 m at 1 m/min, the road 4 columns longer.
name: highway-45mph-20-moving-zone
seed: 7
world:
  work_area:
  - - -25.0
    - -6.6
  - - 335.5
    - -6.6
  - - 335.5
    - 0.9
  - - -25.0
    - 0.9
  features:
  - kind: line
    points:
    - - -25.0
      - -6.6
    - - 335.5
      - -6.6
    label: curb
laser:
  resolution_deg: 0.25
  max_range: 80.0
robot:
  radius: 0.25
  max_speed: 0.5
  safety_distance: 0.8
barrels:
- id: 1
  pose:
  - 0.0
  - -3.6
  - 1.5708
- id: 2
  pose:
  - 13.5
  - -3.6
  - 1.5708
- id: 3
  pose:
  - 27.0
  - -3.6
  - 1.5708
- id: 4
  pose:
  - 40.5
  - -3.6
  - 1.5708
- id: 5
  pose:
  - 54.0
  - -3.6
  - 1.5708
- id: 6
  pose:
  - 67.5
  - -3.6
  - 1.5708
- id: 7
  pose:
  - 81.0
  - -3.6
  - 1.5708
- id: 8
  pose:
  - 94.5
  - -3.6
  - 1.5708
- id: 9
  pose:
  - 108.0
  - -3.6
  - 1.5708
- id: 10
  pose:
  - 121.5
  - -3.6
  - 1.5708
- id: 11
  pose:
  - 135.0
  - -3.6
  - 1.5708
- id: 12
  pose:
  - 148.5
  - -3.6
  - 1.5708
- id: 13
  pose:
  - 162.0
  - -3.6
  - 1.5708
- id: 14
  pose:
  - 175.5
  - -3.6
  - 1.5708
- id: 15
  pose:
  - 189.0
  - -3.6
  - 1.5708
- id: 16
  pose:
  - 202.5
  - -3.6
  - 1.5708
- id: 17
  pose:
  - 216.0
  - -3.6
  - 1.5708
- id: 18
  pose:
  - 229.5
  - -3.6
  - 1.5708
- id: 19
  pose:
  - 243.0
  - -3.6
  - 1.5708
- id: 20
  pose:
  - 256.5
  - -3.6
  - 1.5708
goal:
  lane_closure:
    side: right
    lane_width: 3.6
    speed_mph: 45.0
    start_x: 0.0
    edge_y: -3.0
    lanes: 2
    scale: 1.0
  moving_zone:
    speed: 0.016666666666666666
    length: 30.0
lead:
  start_x: -20.0
  shoulder_y: -6.0
  laser_mount:
  - 0.0
  - 0.5
  - 1.570796
  usable_range: 22.9
  pose_noise:
    gnss_sigma: 0.02
    yaw_sigma: 0.001745
    scale_error_sigma: 0.0
    heading_walk: 0.0
