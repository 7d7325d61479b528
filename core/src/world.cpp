// Work in progress: not yet implemented.
