# Ch*Cls2-1 of the ROSS paper: ground vs. obstacles merged with bushes.
name: cls2_1
names: [ground, obstacles+bushes]
groups:
  ground: [grass, dirt, asphalt, concrete, puddle, mud]
  obstacles+bushes: [bush, vehicle, barrier, log, pole, object, building, person, fence, tree, rubble]
num_classes: ${len:${classes.names}}
