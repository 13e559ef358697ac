# the repository (or wherever ross is installed from)
root_dir: ${ross_root:}
# training data; environment variable ROSS_DATA_DIR overrides
data_dir: ${oc.env:ROSS_DATA_DIR,${paths.root_dir}/data}
# every run's folder is below this one
log_dir: ${paths.root_dir}/outputs
# this run's folder (Hydra's runtime output dir): checkpoints, csv, results.json, confusion.png
output_dir: ${hydra:runtime.output_dir}
