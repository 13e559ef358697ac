# Compact DeepLabv3 (dilated residual backbone at output stride 2-8 + torchvision's ASPP): the
# CPU recipe's network (experiment=study_cpu). Built untrained, no downloads.
_target_: ross.models.deeplabv3_compact
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
width: 24
output_stride: 4
atrous_rates: [2, 4, 6]
dropout: 0.1
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
