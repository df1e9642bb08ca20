"""Environment lighting: spherical harmonics, environment maps and their preparation, SH transfer."""
