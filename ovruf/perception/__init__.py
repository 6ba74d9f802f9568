"""What a navigation method sees: the exact state (`none`), or an overhead camera's frames, late,
noisy and incomplete, with the velocities estimated from them (docs/protocol.md, "Perception")."""
