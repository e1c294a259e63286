# LiftUp: per-frame 22 joints -> 143 markers (right-hand markers x2).
# Cost: ~1 s/step on a 2-core CPU (batch 256), the model of stage_liftup_synthetic_pretrained.yaml (steps per epoch depend on the data); reference size for a GPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the GRAB caches of `graspgen preprocess grab` (docs/data.md) at `cache/grab`;
#   another location: --data.init_args.cache_dir <root>
# Starts from the liftup pretraining backbone (amass), rebuilt from its checkpoint with its sizes; run that first:
#   graspgen fit --config examples/configs/pretrain_liftup_amass.yaml
#   (another checkpoint, of any backbone size: --model.init_args.backbone_ckpt <file>)
#   graspgen fit --config examples/configs/stage_liftup_grab_pretrained.yaml
#   graspgen test --config examples/configs/stage_liftup_grab_pretrained.yaml --ckpt_path runs/stage_liftup_grab_pretrained/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_liftup_grab_pretrained
  max_epochs: 30
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_liftup_grab_pretrained/checkpoints
model:
  class_path: graspgen.stages.LiftUp
  init_args:
    right_hand_weight: 2.0
    lr: 1.0e-4
    weight_decay: 1.0e-4
    # no backbone: the pretraining run's LiftUpTransformer (its sizes, marker_set, center_on_pelvis)
    # and weights are rebuilt from this checkpoint (graspgen.nn.pretrained.backbone_from_checkpoint)
    backbone_ckpt: runs/pretrain_liftup_amass/checkpoints/last.ckpt
    freeze_backbone: false
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/grab
    batch_size: 256
    num_workers: 4
    frame_stride: 2
