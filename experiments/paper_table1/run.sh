#!/usr/bin/env bash
# The ROSS paper's Table 1: the six configurations on one data set, then the table.
#   experiments/paper_table1/run.sh [extra Hydra overrides, e.g. data=h5 data.root=DIR trainer=gpu]
# Paper-length training: pass e.g. trainer.max_steps=-1 trainer.max_epochs=50
#   trainer.val_check_interval=1.0 trainer.check_val_every_n_epoch=1
# The runs go to $ROSS_TABLE_DIR (default outputs/paper_table1), the table beside this script.
set -euo pipefail
cd "$(dirname "$0")/../.."
runs="${ROSS_TABLE_DIR:-outputs/paper_table1}"
python train.py -m experiment=ch1cls3,ch3cls3,ch1cls2_1,ch3cls2_1,ch1cls2_2,ch3cls2_2 \
  hydra.sweep.dir="$runs" "$@"
ross report "$runs" --out experiments/paper_table1/table.md --csv experiments/paper_table1/table.csv
