# TemporalInfilling: start + grasp joints -> a 61-frame motion (refined linear interpolation).
# Cost: ~88 s/step on a 2-core CPU (batch 64) × 50 epochs × 3 steps (small build) ≈ 3.7 h (medium build ≈ 22 h); reference size for a GPU — on a laptop use stage_infilling_synthetic_pretrained_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the built-in synthetic caches (a stand-in for demos and tests, not GRAB) at `cache/synthetic`;
#   another location: --data.init_args.cache_dir <root>
# Starts from the motion_denoising pretraining backbone (synthetic), rebuilt from its checkpoint with its sizes; run that first:
#   graspgen fit --config examples/configs/pretrain_motion_denoising_synthetic.yaml
#   (another checkpoint, of any backbone size: --model.init_args.backbone_ckpt <file>)
#   graspgen fit --config examples/configs/stage_infilling_synthetic_pretrained.yaml
#   graspgen test --config examples/configs/stage_infilling_synthetic_pretrained.yaml --ckpt_path runs/stage_infilling_synthetic_pretrained/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_infilling_synthetic_pretrained
  max_epochs: 50
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_infilling_synthetic_pretrained/checkpoints
model:
  class_path: graspgen.stages.TemporalInfilling
  init_args:
    num_frames: 61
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
    lr: 3.0e-5
    weight_decay: 1.0e-4
    # no backbone: the pretraining run's SpatioTemporalTransformer (its sizes, residual) and
    # weights are rebuilt from this checkpoint (graspgen.nn.pretrained.backbone_from_checkpoint)
    backbone_ckpt: runs/pretrain_motion_denoising_synthetic/checkpoints/last.ckpt
    freeze_backbone: false
data:
  class_path: graspgen.data.GraspMotionDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 64
    num_workers: 0
