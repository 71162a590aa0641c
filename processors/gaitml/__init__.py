"""Learned gait from one pelvis IMU and walking synthesised from two commands (seed 003).

Libraries: :mod:`.session` (columns and labels of a log on the IMU's clock), :mod:`.windows`
(training windows), :mod:`.frames` (heading-free IMU frame), :mod:`.nets` (Bi-LSTM encoder,
MLP decoder), :mod:`.training` (the training loop), :mod:`.modelfile` (what a model file
carries), :mod:`.kalman` (phase/cadence/velocity tracker), :mod:`.zupt` (foot-IMU strapdown
baseline), :mod:`.fourier` (mode-II generator). Processors: :mod:`.gait_encoder`,
:mod:`.zupt_velocity`, :mod:`.synth_fourier`, :mod:`.synth_decoder`.
"""
