# CPU-sized twin of pretrain_masked_marker_synthetic.yaml: ≈ 3 min (0.04 s/step × 4000 steps) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# The same task and data with demo-like sizes (dim 32, depth 2; batch 16) and a step budget
# (max_steps) in place of epochs; it initialises stage_grasp_pose_synthetic_pretrained_cpu.yaml.
#   graspgen fit --config examples/configs/pretrain_masked_marker_synthetic_cpu.yaml
#   graspgen test --config examples/configs/pretrain_masked_marker_synthetic_cpu.yaml --ckpt_path runs/pretrain_masked_marker_synthetic_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_masked_marker_synthetic_cpu
  max_steps: 4000
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_masked_marker_synthetic_cpu/checkpoints
model:
  class_path: graspgen.pretrain.MaskedMarkerPretraining
  init_args:
    backbone:
      class_path: graspgen.nn.MaskedMarkerTransformer
      init_args: {marker_set: f15_p22, dim: 32, depth: 2, num_heads: 4, mlp_ratio: 4.0, dropout: 0.0}
    mask_ratio: 0.15
    input_noise_std: 0.0
    all_markers_weight: 0.0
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
