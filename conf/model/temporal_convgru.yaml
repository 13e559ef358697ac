# Shared per-scan encoder + ConvGRU over the input's stacked scans (oldest to newest) + full-resolution
# decoder; any input.frames (ch1, ch3, ch5), the same parameters for each. Untrained, no downloads.
_target_: ross.models.temporal_net
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
width: 16
dropout: 0.1
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
