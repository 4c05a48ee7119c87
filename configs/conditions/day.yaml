description: clear day, sun from the south-east at 48 deg, crisp shadows, lamps off
lighting: {sun: 1.0, sun_bgr: [0.95, 0.98, 1.0], sky: 0.22, sky_bgr: [1.0, 0.92, 0.84], lamps: 0.0, glow: 0.0, wet_albedo: 1.0}
weather: {visibility_m: 20000.0, veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.98   # only specular-bright surfaces glare
bloom_strength: 0.6
bloom_sigma_px: 3.0
light_glare: 1.0
