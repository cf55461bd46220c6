import bpy

settings = bpy.context.scene.mocap_clean

settings.method = 'wavelet_kalman'
settings.estimate_noise = True
settings.adapt_window_s = 1.0
settings.pop_min_offset_m = 0.005
settings.swap_min_offset_m = 0.01
settings.outlier_max_segment_s = 1.0
settings.outlier_false_alarm = '1e-07'
settings.bridge_max_s = 0.1
settings.holds_are_dropouts = True
settings.smoothing = 1.0
settings.velocity_limit_m_s = 1.5
settings.wavelet = 'db4'
settings.wavelet_levels = 5
settings.wavelet_mode = 'symmetric'
settings.threshold_scale = 1.0
settings.kalman_jerk_variance = 289.0
settings.kalman_noise_m = 0.0052
settings.weak_tracking = 1.0
settings.use_wavelet_acceleration = False
settings.preset = 'CLASSIC_KALMAN'
