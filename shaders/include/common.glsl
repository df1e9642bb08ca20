// Shared constants and helpers for every Luces shader.
const float PI = 3.14159265358979323846;

float saturate(float x) { return clamp(x, 0.0, 1.0); }
