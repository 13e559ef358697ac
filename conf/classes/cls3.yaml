# Ch*Cls3 of the ROSS paper: ground, bushes, obstacles. Groups list RELLIS-3D class names;
# every RELLIS class in no group (void, water, sky) is ignored (training id 255).
name: cls3
names: [ground, bushes, obstacles]
groups:
  ground: [grass, dirt, asphalt, concrete, puddle, mud]
  bushes: [bush]
  obstacles: [vehicle, barrier, log, pole, object, building, person, fence, tree, rubble]
num_classes: ${len:${classes.names}}
