# The radar network (an nn.Module (B, C, H, W) -> (B, K, H, W)); built untrained, no downloads.
_target_: ross.models.deeplabv3
backbone: resnet50   # resnet50 | resnet101 | mobilenet_v3_large
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
aux_loss: false
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
