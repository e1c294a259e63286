# Log to Weights & Biases instead of the default CSV files:
#   graspgen fit --config examples/configs/<task>.yaml --config examples/configs/logger/wandb.yaml
# Works offline: WANDB_MODE=offline graspgen fit ... (sync later with `wandb sync`).
trainer:
  logger:
    class_path: lightning.pytorch.loggers.WandbLogger
    init_args:
      project: graspgen
      save_dir: runs/wandb  # or --trainer.logger.init_args.save_dir <default_root_dir>
      log_model: false
