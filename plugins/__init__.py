"""psalm's built-in plugins, each loaded through the ``psalm`` entry-point group."""
