# GraspPoseVAE: object points -> whole-body grasp poses (markers + contacts).
# Cost: ~26 s/step on a 2-core CPU (batch 64) × 100 epochs × 2 steps (small build) ≈ 86 min (medium build ≈ 8.6 h); reference size for a GPU — on a laptop use stage_grasp_pose_synthetic_cpu.yaml
#   (benchmarks/bench_configs.py, 1 thread on a shared 2-core machine at load average ≈ 5; docs/stages.md#what-each-config-costs)
# Data: the built-in synthetic caches (a stand-in for demos and tests, not GRAB) at `cache/synthetic`;
#   another location: --data.init_args.cache_dir <root>
# From scratch (randomly initialised backbone).
#   graspgen fit --config examples/configs/stage_grasp_pose_synthetic.yaml
#   graspgen test --config examples/configs/stage_grasp_pose_synthetic.yaml --ckpt_path runs/stage_grasp_pose_synthetic/checkpoints/last.ckpt
# See docs/stages.md.
seed_everything: 0
trainer:
  default_root_dir: runs/stage_grasp_pose_synthetic
  max_epochs: 100
  accelerator: auto
  devices: auto
  strategy: auto
  precision: 32-true
  gradient_clip_val: 1.0
  log_every_n_steps: 20
checkpoint:
  dirpath: runs/stage_grasp_pose_synthetic/checkpoints
model:
  class_path: graspgen.stages.GraspPoseVAE
  init_args:
    latent_dim: 16
    dim: 64
    num_heads: 4
    encoder_depth: 2
    decoder_depth: 2
    distance_weight: 5.0
    # the object encoder; its point_dim and global_dim must equal dim
    object_encoder:
      class_path: graspgen.nn.PointCloudEncoder
      init_args: {num_centers: [512, 128], neighbors: 32, dim: 64, point_dim: 64, global_dim: 64, sampling: fps}
    # the refiner: pretrain_masked_marker_synthetic.yaml's backbone
    backbone:
      class_path: graspgen.nn.MaskedMarkerTransformer
      init_args: {marker_set: f15_p22, dim: 64, depth: 6, num_heads: 4, mlp_ratio: 4.0, dropout: 0.0}
    loss:
      class_path: graspgen.nn.GraspPoseLoss
      init_args:
        marker_set: f15_p22
        hand_weight: 3.0
        object_contact_pos_weight: 3.0
        marker_contact_pos_weight: 5.0
        consistency_weight: 1.0
        # KL weight = min(kl_max * (epoch + 1) / kl_anneal_epochs, kl_max)
        kl_max: 0.5
        kl_anneal_epochs: 100
    lr: 5.0e-4
    weight_decay: 5.0e-4
    lr_milestones: [20, 40, 60]
    lr_gamma: 0.5
    # diversity (val/apd, test/apd): K grasps from the prior per object, seeded
    eval_num_samples: 4
    eval_seed: 0
    # the frame of the training grasps; must equal data.init_args.frame
    grasp_frame: approach
data:
  class_path: graspgen.data.GraspPoseDataModule
  init_args:
    cache_dir: cache/synthetic
    batch_size: 64
    num_workers: 0
    # approach: body centroid -> object along +y (jittered); object: random yaw (yaw_augmentation)
    frame: approach
    approach_jitter: 10.0
    yaw_augmentation: true
