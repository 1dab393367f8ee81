"""The world: physics, obstacles, collision and arrival checks, the clock, recording."""
