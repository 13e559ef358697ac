# The radar network (an nn.Module (B, C, H, W) -> (B, K, H, W)); built untrained, no downloads.
_target_: ross.models.lraspp
backbone: mobilenet_v3_large
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
aux_loss: false
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
