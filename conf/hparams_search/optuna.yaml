# @package _global_
# python train.py hparams_search=optuna [hydra.sweeper.n_trials=N]: maximises val/mIoU
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: val/mIoU

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: ${name}
    n_jobs: 1
    direction: maximize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 10
    params:
      optimizer.lr: interval(0.001, 0.05)
      optimizer.momentum: interval(0.8, 0.95)
      data.batch_size: choice(2, 4, 8)
