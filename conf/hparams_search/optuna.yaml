# @package _global_
# python train.py -m hparams_search=optuna [hydra.sweeper.n_trials=N]: maximises val/mIoU
# (-m on the command line: Hydra 1.4 refuses a run mode set by a config group)
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: val/mIoU

hydra:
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
    # keys every optimizer config has (AdamW default, SGD): lr and weight decay, and the batch
    params:
      optimizer.lr: interval(0.0005, 0.01)
      optimizer.weight_decay: interval(0.00001, 0.001)
      data.batch_size: choice(4, 8, 16)
