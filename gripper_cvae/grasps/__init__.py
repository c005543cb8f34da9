"""Grasp datasets' files: their layouts, joint maps and safe reading (see :mod:`.layouts`)."""
