# Ch*Cls2-2 of the ROSS paper: ground merged with bushes vs. obstacles.
name: cls2_2
names: [ground+bushes, obstacles]
groups:
  ground+bushes: [grass, dirt, asphalt, concrete, puddle, mud, bush]
  obstacles: [vehicle, barrier, log, pole, object, building, person, fence, tree, rubble]
num_classes: ${len:${classes.names}}
