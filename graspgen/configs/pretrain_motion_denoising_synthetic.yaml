# Generalized Spatio-Temporal Transformer (DSTformer): denoise / fill masked frames of 61-frame clips (initialises TemporalInfilling).
# Cost: ~88 s/step on a 2-core CPU (batch 64) × 30 epochs × 11 steps (small build) ≈ 8 h (medium build ≈ 81 h); reference size for a GPU — on a laptop use pretrain_motion_denoising_synthetic_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
#   graspgen fit --config examples/configs/pretrain_motion_denoising_synthetic.yaml
#   graspgen test --config examples/configs/pretrain_motion_denoising_synthetic.yaml --ckpt_path runs/pretrain_motion_denoising_synthetic/checkpoints/last.ckpt
# Several GPUs / nodes: add --trainer.strategy ddp --trainer.devices N [--trainer.num_nodes M].
# Data: the built-in synthetic motion cache (`cache/synthetic/motion`). Another location:
#   --data.init_args.cache_dir <root>
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_motion_denoising_synthetic
  max_epochs: 30
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_motion_denoising_synthetic/checkpoints
model:
  class_path: graspgen.pretrain.MotionDenoisingPretraining
  init_args:
    backbone:
      class_path: graspgen.nn.SpatioTemporalTransformer
      init_args: {num_tokens: 23, max_frames: 61, dim: 128, depth: 5, num_heads: 8, mlp_ratio: 4.0, dropout: 0.0, residual: true}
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
    lr: 5.0e-4
    weight_decay: 1.0e-4
    warmup_steps: 500
data:
  class_path: graspgen.data.MotionClipsDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 64
    num_workers: 0
    clip_length: 61
    stride: 10
    eval_stride: 30
