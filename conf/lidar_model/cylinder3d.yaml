# Cylinder3D LIDAR segmentation network (an nn.Module (N, in_features) points + (N,) batch index
# -> (N, K) point logits); the paper's SemanticKITTI sizes. Built untrained, no downloads.
_target_: ross.models.cylinder3d   # the builder exported by ross.models (the module of the same name is shadowed)
num_classes: ???          # the lidar class set's size
in_features: 4            # x, y, z, intensity
grid_size: [480, 360, 32] # cells along rho, phi, z
rho_range: [0.0, 50.0]    # metres
z_range: [-4.0, 2.0]      # metres, sensor frame
init_size: 32
point_refinement: false
weights: null             # no pretrained weights can be downloaded
