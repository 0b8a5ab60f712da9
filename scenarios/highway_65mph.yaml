# rsb scenario generate: 40 barrels close the right lane at 65 mph at full size: full closure (shoulder width 1.5 m, buffer 60 m, downstream taper 30 m); the lead drives the shoulder and drops each barrel beside its target.
name: highway-65mph-40
seed: 7
world:
  work_area:
  - - -57.5
    - -6.6
  - - 1081.48
    - -6.6
  - - 1081.48
    - 0.9
  - - -57.5
    - 0.9
  features:
  - kind: line
    points:
    - - -57.5
      - -6.6
    - - 1081.48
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
  - -32.5
  - -3.6
  - 1.5708
- id: 2
  pose:
  - -16.25
  - -3.6
  - 1.5708
- id: 3
  pose:
  - 0.0
  - -3.6
  - 1.5708
- id: 4
  pose:
  - 19.5
  - -3.6
  - 1.5708
- id: 5
  pose:
  - 39.0
  - -3.6
  - 1.5708
- id: 6
  pose:
  - 58.5
  - -3.6
  - 1.5708
- id: 7
  pose:
  - 78.0
  - -3.6
  - 1.5708
- id: 8
  pose:
  - 97.5
  - -3.6
  - 1.5708
- id: 9
  pose:
  - 117.0
  - -3.6
  - 1.5708
- id: 10
  pose:
  - 136.5
  - -3.6
  - 1.5708
- id: 11
  pose:
  - 156.0
  - -3.6
  - 1.5708
- id: 12
  pose:
  - 175.5
  - -3.6
  - 1.5708
- id: 13
  pose:
  - 195.0
  - -3.6
  - 1.5708
- id: 14
  pose:
  - 214.5
  - -3.6
  - 1.5708
- id: 15
  pose:
  - 234.0
  - -3.6
  - 1.5708
- id: 16
  pose:
  - 273.624
  - -3.6
  - 1.5708
- id: 17
  pose:
  - 313.248
  - -3.6
  - 1.5708
- id: 18
  pose:
  - 352.872
  - -3.6
  - 1.5708
- id: 19
  pose:
  - 392.496
  - -3.6
  - 1.5708
- id: 20
  pose:
  - 432.12
  - -3.6
  - 1.5708
- id: 21
  pose:
  - 471.744
  - -3.6
  - 1.5708
- id: 22
  pose:
  - 511.368
  - -3.6
  - 1.5708
- id: 23
  pose:
  - 550.992
  - -3.6
  - 1.5708
- id: 24
  pose:
  - 590.616
  - -3.6
  - 1.5708
- id: 25
  pose:
  - 630.24
  - -3.6
  - 1.5708
- id: 26
  pose:
  - 669.864
  - -3.6
  - 1.5708
- id: 27
  pose:
  - 709.488
  - -3.6
  - 1.5708
- id: 28
  pose:
  - 749.112
  - -3.6
  - 1.5708
- id: 29
  pose:
  - 788.736
  - -3.6
  - 1.5708
- id: 30
  pose:
  - 828.36
  - -3.6
  - 1.5708
- id: 31
  pose:
  - 867.984
  - -3.6
  - 1.5708
- id: 32
  pose:
  - 907.608
  - -3.6
  - 1.5708
- id: 33
  pose:
  - 947.232
  - -3.6
  - 1.5708
- id: 34
  pose:
  - 986.856
  - -3.6
  - 1.5708
- id: 35
  pose:
  - 1026.48
  - -3.6
  - 1.5708
- id: 36
  pose:
  - 1032.48
  - -3.6
  - 1.5708
- id: 37
  pose:
  - 1038.48
  - -3.6
  - 1.5708
- id: 38
  pose:
  - 1044.48
  - -3.6
  - 1.5708
- id: 39
  pose:
  - 1050.48
  - -3.6
  - 1.5708
- id: 40
  pose:
  - 1056.48
  - -3.6
  - 1.5708
goal:
  lane_closure:
    side: right
    lane_width: 3.6
    speed_mph: 65.0
    start_x: 0.0
    edge_y: -3.0
    lanes: 2
    scale: 1.0
    layout:
      shoulder_width: 1.5
      buffer: 60.0
      downstream_taper: 30.0
lead:
  start_x: -52.5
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
