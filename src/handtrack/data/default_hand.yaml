format: handtrack-hand/1
units: mm
side: right
# Default adult right hand (about 190 mm wrist to middle fingertip), flat and open,
# in the hand frame: +x wrist -> middle finger, +y toward the thumb, +z out of the back.
# Proportions after common anthropometric tables (phalanx lengths of an adult male hand).
rest_joints:
  wrist: [0.0, 0.0, 0.0]
  thumb_cmc: [22.0, 19.0, -6.0]
  thumb_mcp: [56.44, 46.38, -6.0]
  thumb_ip: [82.72, 64.64, -6.0]
  thumb_tip: [104.89, 80.05, -6.0]
  index_mcp: [92.0, 22.0, 0.0]
  index_pip: [133.59, 27.85, 0.0]
  index_dip: [158.35, 31.32, 0.0]
  index_tip: [180.13, 34.39, 0.0]
  middle_mcp: [95.0, 0.0, 0.0]
  middle_pip: [141.0, 0.0, 0.0]
  middle_dip: [169.0, 0.0, 0.0]
  middle_tip: [192.0, 0.0, 0.0]
  ring_mcp: [89.0, -19.0, 0.0]
  ring_pip: [131.58, -24.98, 0.0]
  ring_dip: [158.32, -28.74, 0.0]
  ring_tip: [181.09, -31.94, 0.0]
  little_mcp: [80.0, -36.0, 0.0]
  little_pip: [112.51, -45.94, 0.0]
  little_dip: [132.6, -52.08, 0.0]
  little_tip: [151.72, -57.93, 0.0]
segment_radius:
  thumb_cmc: 11.0
  thumb_mcp: 10.0
  thumb_ip: 9.0
  index_mcp: 9.0
  index_pip: 8.0
  index_dip: 7.0
  middle_mcp: 9.5
  middle_pip: 8.5
  middle_dip: 7.5
  ring_mcp: 9.0
  ring_pip: 8.0
  ring_dip: 7.0
  little_mcp: 8.0
  little_pip: 7.0
  little_dip: 6.5
palm_thickness: 28.0
