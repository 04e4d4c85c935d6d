"""The world: the robots (Table I presets), their dynamics and controller, and the obstacles and maps
around them."""
