# CPU-sized twin of stage_grasp_pose_synthetic.yaml: ≈ 9 min (0.5 s/step × 600 steps + validation; a whole fit took 8 min 51 s) on a 2-core CPU
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# GraspPoseVAE with graspgen demo's sizes (dim 32, depth 1, refiner 32x2, object centres (64, 16),
# 128 attention points; batch 16) and a step budget (max_steps) in place of epochs.
# Data: the built-in synthetic caches at `cache/synthetic`; another location: --data.init_args.cache_dir <root>
#   graspgen fit --config examples/configs/stage_grasp_pose_synthetic_cpu.yaml
#   graspgen test --config examples/configs/stage_grasp_pose_synthetic_cpu.yaml --ckpt_path runs/stage_grasp_pose_synthetic_cpu/checkpoints/last.ckpt
seed_everything: 0
trainer:
  default_root_dir: runs/stage_grasp_pose_synthetic_cpu
  max_steps: 600
  check_val_every_n_epoch: 10  # ~8 steps an epoch on the small build; validation samples grasps
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_grasp_pose_synthetic_cpu/checkpoints
model:
  class_path: graspgen.stages.GraspPoseVAE
  init_args:
    latent_dim: 16
    dim: 32
    num_heads: 4
    encoder_depth: 1
    decoder_depth: 1
    distance_weight: 5.0
    attention_points: 128
    # the object encoder; its point_dim and global_dim must equal dim
    object_encoder:
      class_path: graspgen.nn.PointCloudEncoder
      init_args: {num_centers: [64, 16], neighbors: 16, dim: 32, point_dim: 32, global_dim: 32, sampling: fps}
    # the refiner: pretrain_masked_marker_synthetic_cpu.yaml's backbone
    backbone:
      class_path: graspgen.nn.MaskedMarkerTransformer
      init_args: {marker_set: f15_p22, dim: 32, depth: 2, num_heads: 4, mlp_ratio: 4.0, dropout: 0.0}
    loss:
      class_path: graspgen.nn.GraspPoseLoss
      init_args:
        marker_set: f15_p22
        hand_weight: 3.0
        object_contact_pos_weight: 3.0
        marker_contact_pos_weight: 5.0
        # a heavy marker term and a low KL weight keep the samples body-shaped in a short run (as graspgen demo)
        marker_weight: 10.0
        consistency_weight: 1.0
        # KL weight = min(kl_max * (epoch + 1) / kl_anneal_epochs, kl_max); the small grasp split is ~8 steps an epoch
        kl_max: 0.005
        kl_anneal_epochs: 40
    lr: 2.0e-3
    weight_decay: 5.0e-4
    lr_milestones: [45, 60]
    lr_gamma: 0.3
    eval_num_samples: 4
    eval_seed: 0
    # the frame of the training grasps; must equal data.init_args.frame
    grasp_frame: approach
data:
  class_path: graspgen.data.GraspPoseDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 16
    num_workers: 0
    frame: approach
    approach_jitter: 10.0
    yaw_augmentation: true
