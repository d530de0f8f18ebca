"""bindbot engine: the simulation (field, cues, robot, world, controller, experiments). Knows nothing of game or app."""
