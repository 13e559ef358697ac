# The digital twin (the default data config): the `default` preset's raw sequences are generated
# under ${paths.data_dir}/twin/<preset>/raw on first use, then labelled into <preset>/h5.
#   python train.py data=twin data.generate.sim.preset=quick labels/odometry@data.generate.odometry=kiss_icp
# `generate` is the label-generation config (conf/labels/labels.yaml, composed here by Hydra); its
# groups are chosen as labels/<group>@data.generate.<group>=<option>, its keys set as data.generate.<key>.
defaults:
  - h5
  - /labels@generate: labels
  - _self_

root: ${paths.data_dir}/twin/${data.generate.sim.preset}/h5
generate:
  source:
    extrinsics: calibrated   # the rig's calibration session (calib preset, same seed) through `ross calib`;
                             # nominal = calib.yaml as recorded, truth = truth/calib.yaml, or a calib file
  raw_dir: ${paths.data_dir}/twin/${data.generate.sim.preset}/raw
  out_dir: ${data.root}
  workers: 2
  sim:
    preset: default
    seed: 0
    overrides: []
