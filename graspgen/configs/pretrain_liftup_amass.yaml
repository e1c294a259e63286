# Generalized LiftUp Transformer: 22 joints -> 143 markers per frame, right hand x3 (initialises LiftUp).
# Cost: ~1.7 s/step on a 2-core CPU (batch 256), the model of pretrain_liftup_synthetic.yaml (steps per epoch depend on the data); reference size for a GPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
#   graspgen fit --config examples/configs/pretrain_liftup_amass.yaml
#   graspgen test --config examples/configs/pretrain_liftup_amass.yaml --ckpt_path runs/pretrain_liftup_amass/checkpoints/last.ckpt
# Several GPUs / nodes: add --trainer.strategy ddp --trainer.devices N [--trainer.num_nodes M].
# Data: an AMASS motion cache written by the AMASS preprocessor (`cache/amass/motion`; train
# HumanEva, ACCAD, CMU, DanceDB, Eyes_Japan_Dataset; val HUMAN4D, KIT; GRAB s9/s10 excluded).
# Another location: --data.init_args.cache_dir <root>
seed_everything: 0
trainer:
  default_root_dir: runs/pretrain_liftup_amass
  max_epochs: 100
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/pretrain_liftup_amass/checkpoints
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
    cache_dir: cache/amass
    batch_size: 256
    num_workers: 4
    frame_stride: 5
