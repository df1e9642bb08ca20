"""Scene loaders (USD, JSON) and image writers."""
