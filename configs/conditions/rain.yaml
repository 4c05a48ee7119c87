# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: daytime rain under overcast, no direct sun, wet dark ground, streaks, drops on the lens, 1.5 km visibility
lighting: {sun: 0.0, sky: 0.3, sky_bgr: [1.0, 0.97, 0.95], lamps: 0.0, glow: 0.0, wet_albedo: 0.65}
weather: {visibility_m: 1500.0, fog_bgr: [0.85, 0.85, 0.85], fog_brightness: 1.0, veil: 0.25, rain_streaks: 500, streak_brightness: 0.5, lens_drops: 16, drop_period_s: 4.0}
bloom_threshold: 0.98
bloom_strength: 0.5
bloom_sigma_px: 6.0
light_glare: 1.0
