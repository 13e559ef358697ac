#!/usr/bin/env python
"""Evaluate a checkpoint: ``python eval.py ckpt_path=PATH split=val [experiment=...]``.

Writes ``results.json`` and ``confusion.png`` in the run folder; logic in :mod:`ross.evaluate`.
"""

import hydra
from omegaconf import DictConfig

from ross.config import HYDRA_VERSION_BASE  # importing it registers the ${len:} and ${ross_root:} resolvers
from ross.evaluate import evaluate
from ross.utils.instantiate import exit_on_ross_error


@hydra.main(**HYDRA_VERSION_BASE, config_path="conf", config_name="eval")
@exit_on_ross_error("eval.py")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
