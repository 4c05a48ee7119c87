# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: civil dusk, a low warm sun, blue sky light, lamps on; about 1/40 of day light (auto-gain ~2x)
lighting: {sun: 0.02, sun_bgr: [0.45, 0.7, 1.0], sky: 0.012, sky_bgr: [1.0, 0.78, 0.66], lamps: 1.0, glow: 0.002, wet_albedo: 1.0}
weather: {visibility_m: 6000.0, fog_bgr: [0.85, 0.75, 0.75], veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.95
bloom_strength: 1.0
bloom_sigma_px: 4.0
light_glare: 1.0
