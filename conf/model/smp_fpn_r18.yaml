# segmentation-models-pytorch FPN on ResNet-18 (the optional `smp` extra: pip install -e '.[smp]').
# Untrained (encoder_weights=None), any H x W (padded to the encoder's stride inside, cropped back).
_target_: ross.models.smp_net
arch: fpn
encoder: resnet18
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
encoder_depth: 5
options: null      # further keyword arguments of smp's architecture (decoder_channels, ...)
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
