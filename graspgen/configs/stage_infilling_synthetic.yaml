# TemporalInfilling: start + grasp joints -> a 61-frame motion (refined linear interpolation).
# Cost: ~88 s/step on a 2-core CPU (batch 64) × 50 epochs × 3 steps (small build) ≈ 3.7 h (medium build ≈ 22 h); reference size for a GPU — on a laptop use stage_infilling_synthetic_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the built-in synthetic caches (a stand-in for demos and tests, not GRAB) at `cache/synthetic`;
#   another location: --data.init_args.cache_dir <root>
# From scratch (randomly initialised backbone).
#   graspgen fit --config examples/configs/stage_infilling_synthetic.yaml
#   graspgen test --config examples/configs/stage_infilling_synthetic.yaml --ckpt_path runs/stage_infilling_synthetic/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_infilling_synthetic
  max_epochs: 50
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_infilling_synthetic/checkpoints
model:
  class_path: graspgen.stages.TemporalInfilling
  init_args:
    num_frames: 61
    # the refining network: pretrain_motion_denoising_synthetic.yaml's backbone. Residual (input + a correction),
    # so scratch and pretrained runs differ only in initialisation; from scratch its zeroed
    # output layer starts at the linear interpolation.
    backbone:
      class_path: graspgen.nn.SpatioTemporalTransformer
      init_args: {num_tokens: 23, max_frames: 61, dim: 128, depth: 5, num_heads: 8, mlp_ratio: 4.0, dropout: 0.0, residual: true}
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
    lr: 3.0e-4
    weight_decay: 1.0e-4
data:
  class_path: graspgen.data.GraspMotionDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 64
    num_workers: 0
