# The town around the vertiport (sitl/world/config.py documents every field, unit and range).
seed: 7                      # layout seed: the town is fixed for the project, like a real one
extent_m: 420.0              # half side of the generated town, m
block_size_m: [70.0, 120.0]  # min, max block side, m
road_width_m: 14.0
sidewalk_m: 3.0
street_light_spacing_m: 30.0
building_fraction: 0.55
parking_fraction: 0.25
sun_azimuth_deg: 140.0       # shadows fall to the north-west
sun_elevation_deg: 48.0
surroundings: true
pad:                         # the target: at home, 20 m touchdown square on a 34 m apron
  north_m: 0.0
  east_m: 0.0
  heading_deg: 0.0
  tlof_size_m: 20.0
  apron_size_m: 34.0
  perimeter_lights: 24
  floodlights: 4
distractor:                  # a classic rooftop helipad, ~110 m from the target
  enabled: true
  north_m: -70.0
  east_m: 85.0
  size_m: 15.0
texture:                     # level k: texel 0.025 * 2**k m, 2048 texels, centred on the pad
  base_texel_m: 0.025
  level_size_px: 2048
  levels: 5
