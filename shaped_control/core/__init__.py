"""Pure numpy core: shapers, trajectories, plant, controllers, simulation, metrics."""
