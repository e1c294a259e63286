# CPU-sized twin of stage_liftup_synthetic_pretrained.yaml: ≈ 2.5 min (0.06 s/step × 2400 steps) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# LiftUp with graspgen demo's sizes (the checkpoint's dim 64, depth 3, decoder depth 1; cosine schedule; batch 16)
# and a step budget (max_steps) in place of epochs.
# Data: the built-in synthetic approach clips at `cache/synthetic/grasp_motion`; another location: --data.init_args.cache_dir <root>
# Starts from the liftup pretraining twin's backbone, rebuilt from its checkpoint with its sizes; run that first:
#   graspgen fit --config examples/configs/pretrain_liftup_synthetic_cpu.yaml
#   graspgen fit --config examples/configs/stage_liftup_synthetic_pretrained_cpu.yaml
#   graspgen test --config examples/configs/stage_liftup_synthetic_pretrained_cpu.yaml --ckpt_path runs/stage_liftup_synthetic_pretrained_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/stage_liftup_synthetic_pretrained_cpu
  max_steps: 2400
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_liftup_synthetic_pretrained_cpu/checkpoints
model:
  class_path: graspgen.stages.LiftUp
  init_args:
    right_hand_weight: 2.0
    lr: 5.0e-4
    weight_decay: 1.0e-4
    lr_schedule: cosine
    # no backbone: the pretraining run's LiftUpTransformer (its sizes, marker_set, center_on_pelvis)
    # and weights are rebuilt from this checkpoint (graspgen.nn.pretrained.backbone_from_checkpoint)
    backbone_ckpt: runs/pretrain_liftup_synthetic_cpu/checkpoints/last.ckpt
    freeze_backbone: false
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/synthetic/grasp_motion
    batch_size: 16
    num_workers: 0
    frame_stride: 2
