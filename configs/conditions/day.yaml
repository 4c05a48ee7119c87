# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: clear day, sun from the south-east at 48 deg, crisp shadows, lamps off
lighting: {sun: 1.0, sun_bgr: [0.95, 0.98, 1.0], sky: 0.22, sky_bgr: [1.0, 0.92, 0.84], lamps: 0.0, glow: 0.0, wet_albedo: 1.0}
weather: {visibility_m: 20000.0, veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.98
bloom_strength: 0.0     # no lamps by day: no glare
bloom_sigma_px: 3.0
light_glare: 1.0
