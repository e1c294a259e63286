# CPU-sized twin of stage_infilling_synthetic.yaml: ≈ 5 min (1.0 s/step × 300 steps) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# TemporalInfilling with graspgen demo's sizes (dim 32, depth 2; batch 16) and a step budget
# (max_steps) in place of epochs.
# Data: the built-in synthetic caches at `cache/synthetic`; another location: --data.init_args.cache_dir <root>
#   graspgen fit --config examples/configs/stage_infilling_synthetic_cpu.yaml
#   graspgen test --config examples/configs/stage_infilling_synthetic_cpu.yaml --ckpt_path runs/stage_infilling_synthetic_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/stage_infilling_synthetic_cpu
  max_steps: 300
  check_val_every_n_epoch: 5  # ~9 steps an epoch on the small build
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_infilling_synthetic_cpu/checkpoints
model:
  class_path: graspgen.stages.TemporalInfilling
  init_args:
    num_frames: 61
    # the refining network: pretrain_motion_denoising_synthetic_cpu.yaml's backbone. Residual (input + a correction),
    # so scratch and pretrained runs differ only in initialisation; from scratch its zeroed
    # output layer starts at the linear interpolation.
    backbone:
      class_path: graspgen.nn.SpatioTemporalTransformer
      init_args: {num_tokens: 23, max_frames: 61, dim: 32, depth: 2, num_heads: 4, mlp_ratio: 4.0, dropout: 0.0, residual: true}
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
data:
  class_path: graspgen.data.GraspMotionDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 16
    num_workers: 0
