// Exact Euclidean distance to the nearest ink pixel within a window, in two
// separable passes (the outline and the `edges` style's round dilation):
//   pass 1: row_distance    -- horizontal distance to the nearest ink (> 0.5) pixel
//                              of the row, within `window`
//   pass 2: window_distance -- min over the column of dx^2 + dy^2, i.e. the exact
//                              distance inside the (2 window + 1)^2 square
// Widened lines are round, not square, at O(window) taps per pixel.  A constant
// `window` (a define) lets the compiler unroll the loops.

float row_distance(sampler2D ink, ivec2 p, int window) {
    float best = 1e4;
    for (int dx = -window; dx <= window; ++dx)
        if (fetch(ink, p + ivec2(dx, 0)).x > 0.5) best = min(best, float(abs(dx)));
    return best;
}

// row_distance of the second channel
float row_distance2(sampler2D ink, ivec2 p, int window) {
    float best = 1e4;
    for (int dx = -window; dx <= window; ++dx)
        if (fetch(ink, p + ivec2(dx, 0)).y > 0.5) best = min(best, float(abs(dx)));
    return best;
}

// window_distance of the second channel
float window_distance2(sampler2D row_dist, ivec2 p, int window) {
    float best = 1e8;
    for (int dy = -window; dy <= window; ++dy) {
        float dx = fetch(row_dist, p + ivec2(0, dy)).y;
        best = min(best, dx * dx + float(dy * dy));
    }
    return sqrt(best);
}

float window_distance(sampler2D row_dist, ivec2 p, int window) {
    float best = 1e8;
    for (int dy = -window; dy <= window; ++dy) {
        float dx = fetch(row_dist, p + ivec2(0, dy)).x;
        best = min(best, dx * dx + float(dy * dy));
    }
    return sqrt(best);
}
