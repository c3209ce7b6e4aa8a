# The run logger, built by hydra.utils.instantiate(cfg.logger, run_dir=...): any class with
# scalars(values, step), image(tag, png, step), hparams(params, metrics) and close().
_target_: harv_torchrl.training.logging.RunLogger
backend: none
