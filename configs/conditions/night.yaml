# Condition preset: fields, units and ranges in sitl/camera/config.py (ConditionConfig). Radiance 1 = white in full sun.
# lighting: sun/sky irradiance and colour (BGR), lamps (0 off, 1 nominal), glow (lit skylights), wet_albedo (wet ground).
# weather: visibility_m (fog extinction 3.912/V), veil (contrast lost in rain), rain_streaks, lens_drops per frame.
description: moonless urban night, 1e-5 of day sky light; street lamps (sodium), floodlit pad, green edge lights
lighting: {sun: 0.0, sky: 1.5e-5, sky_bgr: [1.0, 0.8, 0.75], lamps: 1.0, glow: 0.003, wet_albedo: 1.0}
weather: {visibility_m: 8000.0, fog_bgr: [0.6, 0.75, 0.9], fog_brightness: 1.0, veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.9    # lamps saturate the sensor at max exposure and bloom
bloom_strength: 1.5
bloom_sigma_px: 5.0
light_glare: 1.0
