# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: "daytime fog, 250 m visibility; the ground fades with distance (at 120 m up little contrast is left)"
lighting: {sun: 0.1, sun_bgr: [0.95, 0.98, 1.0], sky: 0.35, sky_bgr: [1.0, 0.98, 0.96], lamps: 0.0, glow: 0.0, wet_albedo: 0.9}
weather: {visibility_m: 250.0, fog_bgr: [0.93, 0.93, 0.92], fog_brightness: 1.0, veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.98
bloom_strength: 0.5
bloom_sigma_px: 8.0
light_glare: 1.0
