"""Motion augmentation: synthesise new motions from a small set of BVH clips (seed 004).

Modules, one idea each: :mod:`.bvh_writer` (BVH text out, same skeleton), :mod:`.motion`
(clips as feature arrays and back), :mod:`.metrics` (min-DTW, MMD), :mod:`.models` (LSTM VAE
with frame/sequence discriminators, GAN baseline), :mod:`.train` (training loops),
:mod:`.ik` (damped least-squares IK with joint limits, keyframe target propagation),
:mod:`.timescale` (temporal scaling), :mod:`.generate` (the ``motionlog augment`` methods and
provenance).
"""
