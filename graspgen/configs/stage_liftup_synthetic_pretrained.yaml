# LiftUp: per-frame 22 joints -> 143 markers (right-hand markers x2).
# Cost: ~1 s/step on a 2-core CPU (batch 256) × 30 epochs × 17 steps (small build) ≈ 9 min (medium build ≈ 53 min); reference size for a GPU — on a laptop use stage_liftup_synthetic_pretrained_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the built-in synthetic approach clips (a stand-in for demos and tests, not GRAB) at `cache/synthetic/grasp_motion`,
#   like GRAB, whose cache holds grasp_motion/ only (pretraining uses the general motion/ cache);
#   another location: --data.init_args.cache_dir <root>
# Starts from the liftup pretraining backbone (synthetic), rebuilt from its checkpoint with its sizes; run that first:
#   graspgen fit --config examples/configs/pretrain_liftup_synthetic.yaml
#   (another checkpoint, of any backbone size: --model.init_args.backbone_ckpt <file>)
#   graspgen fit --config examples/configs/stage_liftup_synthetic_pretrained.yaml
#   graspgen test --config examples/configs/stage_liftup_synthetic_pretrained.yaml --ckpt_path runs/stage_liftup_synthetic_pretrained/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_liftup_synthetic_pretrained
  max_epochs: 30
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_liftup_synthetic_pretrained/checkpoints
model:
  class_path: graspgen.stages.LiftUp
  init_args:
    right_hand_weight: 2.0
    lr: 1.0e-4
    weight_decay: 1.0e-4
    # no backbone: the pretraining run's LiftUpTransformer (its sizes, marker_set, center_on_pelvis)
    # and weights are rebuilt from this checkpoint (graspgen.nn.pretrained.backbone_from_checkpoint)
    backbone_ckpt: runs/pretrain_liftup_synthetic/checkpoints/last.ckpt
    freeze_backbone: false
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/synthetic/grasp_motion
    batch_size: 256
    num_workers: 0
    frame_stride: 2
