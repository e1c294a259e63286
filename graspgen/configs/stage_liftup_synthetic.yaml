# LiftUp: per-frame 22 joints -> 143 markers (right-hand markers x2).
# Cost: ~1 s/step on a 2-core CPU (batch 256) × 30 epochs × 17 steps (small build) ≈ 9 min (medium build ≈ 53 min); reference size for a GPU — on a laptop use stage_liftup_synthetic_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the built-in synthetic approach clips (a stand-in for demos and tests, not GRAB) at `cache/synthetic/grasp_motion`,
#   like GRAB, whose cache holds grasp_motion/ only (pretraining uses the general motion/ cache);
#   another location: --data.init_args.cache_dir <root>
# From scratch (randomly initialised backbone).
#   graspgen fit --config examples/configs/stage_liftup_synthetic.yaml
#   graspgen test --config examples/configs/stage_liftup_synthetic.yaml --ckpt_path runs/stage_liftup_synthetic/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_liftup_synthetic
  max_epochs: 30
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_liftup_synthetic/checkpoints
model:
  class_path: graspgen.stages.LiftUp
  init_args:
    # the network: pretrain_liftup_synthetic.yaml's backbone (markers relative to the pelvis)
    backbone:
      class_path: graspgen.nn.LiftUpTransformer
      init_args: {num_joints: 22, marker_set: f15_p22, dim: 64, depth: 6, num_heads: 4, decoder_depth: 2, mlp_ratio: 4.0, dropout: 0.0, center_on_pelvis: true}
    right_hand_weight: 2.0
    lr: 1.0e-3
    weight_decay: 1.0e-4
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/synthetic/grasp_motion
    batch_size: 256
    num_workers: 0
    frame_stride: 2
