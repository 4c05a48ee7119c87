description: civil dusk, a weak warm sun, blue sky light, lamps just on; about 1/15 of day light
lighting: {sun: 0.05, sun_bgr: [0.45, 0.7, 1.0], sky: 0.025, sky_bgr: [1.0, 0.78, 0.66], lamps: 1.0, glow: 0.002, wet_albedo: 1.0}
weather: {visibility_m: 6000.0, fog_bgr: [0.85, 0.75, 0.75], veil: 0.0, rain_streaks: 0, lens_drops: 0}
bloom_threshold: 0.95
bloom_strength: 1.0
bloom_sigma_px: 4.0
light_glare: 1.0
