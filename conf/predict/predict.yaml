# Primary config of `ross predict` (its own Hydra root): a trained radar model on new scans.
#   ross predict ckpt=RUN/checkpoints/last.ckpt input=PATH out=DIR [grid.size_px=N grid.resolution_m=R]
ckpt: ???             # a train.py checkpoint: it records its input (frames, normalisation and statistics, grid, classes)
input: ???            # <sequence>.h5 or a folder of them | a folder of Navtech polar PNGs (or a sequence folder
                      # with radar/, or a folder of those) | a ROS bag (ROS 2 bag folder, .bag file) or a folder of bags
out: ???              # out/<sequence>/: classes.npz, overlay/<t_us>.png, <sequence>.gif, predict.json
grid:                 # the Cartesian grid of PNG and bag inputs (HDF5 files have their own)
  size_px: null       # null = the checkpoint's training grid
  resolution_m: null
png:                  # reading Navtech PNGs (a calib.yaml beside radar/ is used when present)
  layout: auto        # auto (recognised by content) | ross16 | oxford | boreas | radiate
  bin_resolution_m: null
  encoder_size: null
bag:                  # reading ROS bags (as `ross labels source=rosbag`)
  radar_topic: /navtech/fft_data
  calib: null         # a calib.yaml for every bag (null = found beside/inside each bag)
  resolution_m: null  # overrides the radar bin size of the calib
batch_size: 8         # scans per forward pass
device: auto          # auto (CUDA when present) | cpu | cuda
gif_fps: 4            # the animated GIF's frames per second (a Navtech radar turns at 4 Hz)
gif_max_frames: 200   # at most this many scans in the GIF (evenly spaced); every scan has its overlay PNG
progress: true        # rich progress bars
