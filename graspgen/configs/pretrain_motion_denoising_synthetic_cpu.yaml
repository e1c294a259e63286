# CPU-sized twin of pretrain_motion_denoising_synthetic.yaml: ≈ 8 min (1.0 s/step × 500 steps; a whole fit with validation took 7 min 4 s) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# The same task and data with demo-like sizes (dim 32, depth 2; batch 16) and a step budget
# (max_steps) in place of epochs; it initialises stage_infilling_synthetic_pretrained_cpu.yaml.
#   graspgen fit --config examples/configs/pretrain_motion_denoising_synthetic_cpu.yaml
#   graspgen test --config examples/configs/pretrain_motion_denoising_synthetic_cpu.yaml --ckpt_path runs/pretrain_motion_denoising_synthetic_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_motion_denoising_synthetic_cpu
  max_steps: 500
  check_val_every_n_epoch: 2  # ~41 steps an epoch on the small build
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_motion_denoising_synthetic_cpu/checkpoints
model:
  class_path: graspgen.pretrain.MotionDenoisingPretraining
  init_args:
    backbone:
      class_path: graspgen.nn.SpatioTemporalTransformer
      init_args: {num_tokens: 23, max_frames: 61, dim: 32, depth: 2, num_heads: 4, mlp_ratio: 4.0, dropout: 0.0, residual: true}
    noise_std: 0.02
    frame_mask_ratio: 0.15
    # L = alpha*recon + beta*vel + gamma*accel + delta*pelvis + zeta*foot (docs/conventions.md#reference-settings)
    loss:
      class_path: graspgen.nn.InfillingLoss
      init_args:
        alpha: 0.6
        beta: 0.1
        gamma: 0.05
        delta: 0.1
        zeta: 0.15
        pelvis_token_weight: 5.0
        leg_weight: 2.0
    lr: 1.0e-3
    weight_decay: 1.0e-4
    warmup_steps: 50
data:
  class_path: graspgen.data.MotionClipsDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 16
    num_workers: 0
    clip_length: 61
    stride: 10
    eval_stride: 30
