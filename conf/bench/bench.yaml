# Primary config of `ross bench`, its own Hydra root (keys like `input` are not the training groups)
# (the model zoo's table: cost of every radar model config at the
# data's input size, joined with the quality of the trained runs found under `runs`):
#   ross bench [models=[deeplabv3_compact,lraspp]] [input=ch3] [classes=cls3] [size_px=128] [runs=outputs] [out=DIR]
models: null          # null = every conf/model/*.yaml; or a list of names
input: ch1            # the input config (in_channels = its frames)
classes: cls3         # the class set (num_classes)
size_px: 128          # the grid the models run on (the twin's default grid is 128 px at 0.25 m)
device: cpu           # or cuda (when one is present)
threads: 1            # torch CPU threads, stated in the table
warmup: 2             # untimed forward passes first
repeats: 5            # timed forward passes (the median is reported)
batch: 8              # the throughput batch
runs: ${ross_root:}/outputs   # results.json files of trained runs are looked for under here
out: null             # a folder for zoo.md and zoo.csv (null: print only)
