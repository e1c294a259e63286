# CPU-sized twin of pretrain_liftup_synthetic.yaml: ≈ 4 min (0.06 s/step × 4000 steps) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# The same task and data with demo-like sizes (dim 64, depth 3, decoder depth 1; batch 16) and a
# step budget (max_steps) in place of epochs; it initialises stage_liftup_synthetic_pretrained_cpu.yaml.
#   graspgen fit --config examples/configs/pretrain_liftup_synthetic_cpu.yaml
#   graspgen test --config examples/configs/pretrain_liftup_synthetic_cpu.yaml --ckpt_path runs/pretrain_liftup_synthetic_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_liftup_synthetic_cpu
  max_steps: 4000
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_liftup_synthetic_cpu/checkpoints
model:
  class_path: graspgen.pretrain.LiftUpPretraining
  init_args:
    backbone:
      class_path: graspgen.nn.LiftUpTransformer
      init_args: {num_joints: 22, marker_set: f15_p22, dim: 64, depth: 3, num_heads: 4, decoder_depth: 1, mlp_ratio: 4.0, dropout: 0.0, center_on_pelvis: true}
    right_hand_weight: 3.0
    joint_noise_std: 0.0
    lr: 2.0e-3
    weight_decay: 1.0e-4
    warmup_steps: 100
data:
  class_path: graspgen.data.FramesDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 16
    num_workers: 0
    frame_stride: 2
