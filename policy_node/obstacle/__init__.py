"""Vision-based obstacle avoidance in the RMP action space (thesis chapter 7): env, TD3, results."""
