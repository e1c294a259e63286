# Generalized LiftUp Transformer: 22 joints -> 143 markers per frame, right hand x3 (initialises LiftUp).
# Cost: ~1.7 s/step on a 2-core CPU (batch 256) × 30 epochs × 22 steps (small build) ≈ 18 min (medium build ≈ 3 h); reference size for a GPU — on a laptop use pretrain_liftup_synthetic_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
#   graspgen fit --config examples/configs/pretrain_liftup_synthetic.yaml
#   graspgen test --config examples/configs/pretrain_liftup_synthetic.yaml --ckpt_path runs/pretrain_liftup_synthetic/checkpoints/last.ckpt
# Several GPUs / nodes: add --trainer.strategy ddp --trainer.devices N [--trainer.num_nodes M].
# Data: the built-in synthetic motion cache (`cache/synthetic/motion`). Another location:
#   --data.init_args.cache_dir <root>
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_liftup_synthetic
  max_epochs: 30
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_liftup_synthetic/checkpoints
model:
  class_path: graspgen.pretrain.LiftUpPretraining
  init_args:
    backbone:
      class_path: graspgen.nn.LiftUpTransformer
      init_args: {num_joints: 22, marker_set: f15_p22, dim: 64, depth: 6, num_heads: 4, decoder_depth: 2, mlp_ratio: 4.0, dropout: 0.0, center_on_pelvis: true}
    right_hand_weight: 3.0
    joint_noise_std: 0.0
    lr: 1.0e-3
    weight_decay: 1.0e-4
    warmup_steps: 500
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 256
    num_workers: 0
    frame_stride: 2
