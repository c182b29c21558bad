"""The boat's own software: what it senses, decides and commands, on its own clock."""
