# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: night with rain, wet ground, 800 m visibility, streaks lit by the lamps, lens drops, wide halos
lighting: {sun: 0.0, sky: 1.5e-5, sky_bgr: [1.0, 0.8, 0.75], lamps: 1.0, glow: 0.003, wet_albedo: 0.65}
weather: {visibility_m: 800.0, fog_bgr: [0.55, 0.7, 0.9], fog_brightness: 1.0, veil: 0.3, rain_streaks: 600, streak_brightness: 2.5, lens_drops: 20, drop_period_s: 4.0}
bloom_threshold: 0.85
bloom_strength: 2.0
bloom_sigma_px: 9.0
light_glare: 1.0
