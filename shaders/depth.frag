// Shadow pass: depth only (the depth buffer is the output).
void main() {}
