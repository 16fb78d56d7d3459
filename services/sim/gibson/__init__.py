"""Gibson houses from SemExp-format semantic maps: safe import, scenes, protocol, episodes."""
