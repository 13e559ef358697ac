"""Radar segmentation networks: keyword-only builders used as ``_target_`` in ``conf/model``.

Any ``nn.Module`` mapping ``(B, C, H, W)`` to logits ``(B, K, H, W)`` works with the task;
see :mod:`ross.models.segmentation` (torchvision), :mod:`ross.models.deeplab_compact`,
:mod:`ross.models.polar`, :mod:`ross.models.temporal` and :mod:`ross.models.smp` (the optional
``smp`` extra) for the builders shipped. The LIDAR network
:func:`cylinder3d` (``conf/lidar_model``) maps points ``(N, C)`` + batch index ``(N,)`` to point
logits ``(N, K)``.
"""

from ross.models.adapt import adapt_first_conv
from ross.models.cylinder3d import Cylinder3D, cylinder3d
from ross.models.deeplab_compact import CompactDeepLabV3, deeplabv3_compact
from ross.models.polar import PolarNet, polar_net
from ross.models.segmentation import SegmentationNet, deeplabv3, fcn, load_net_checkpoint, lraspp
from ross.models.smp import smp_net
from ross.models.temporal import TemporalNet, temporal_net

__all__ = ["CompactDeepLabV3", "Cylinder3D", "PolarNet", "SegmentationNet", "TemporalNet", "adapt_first_conv",
           "cylinder3d", "deeplabv3", "deeplabv3_compact", "fcn", "load_net_checkpoint", "lraspp", "polar_net",
           "smp_net", "temporal_net"]
